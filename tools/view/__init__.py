"""Looking at runs: one figure of any run folder (`figure`), and the rerun viewer's view of a
recorded or running one (`stream`: robot in 3D, every signal, the PV-RNN's latent state)."""
