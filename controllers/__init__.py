"""PID joint control, the gain-fusion target law, safety limiting, and the fixed-rate loop.

Entry points: `torobo.controllers.build.build_loop(config, robot, planner, ...)` returns a
`torobo.controllers.loop.ControlLoop`; `loop.run(seconds)` returns a `RunResult`. Planners for
`torobo run` are registered in `torobo.controllers.planner_registry.PLANNERS`; recordings are opened
with `torobo.controllers.recorder.load_run(folder)`. See docs/control.md.
"""
