"""The small sweep the sweep tests share: pendulum-friction compressed to 4 s."""

BASE = {
    "duration_s": 4.0,
    "friction_switch_s": 1.0,
    "adapt_on_s": 1.0,
    "collect_on_s": 1.0,
    "first_update_s": 2.0,
    "buffer_s": 1.0,
    "update_steps": 20,
    "learning_rate": 1e-3,
    "window_s": 1.0,
}
GRID = {"slow_period_s": [0.5, 1.0], "seed": [0, 1], "amplitude": [0.3, 0.5]}
