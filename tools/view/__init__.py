"""Looking at runs: one figure of any run folder (`figure`), a training run's log as the
paper's training figure (`training`), and the rerun viewer's view of a recorded or running
one (`stream`: robot in 3D, every signal, the PV-RNN's latent state)."""
