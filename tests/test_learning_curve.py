"""tools/analysis/learning_curve.py: per-epoch values from a run's CSV log, on a log written by hand."""

from tools.analysis.learning_curve import read_run

LOG = """epoch,step,actor_critic/entropy,env/return,env/steps,time/epoch_s,diagnostics/latent_error_step1
0,9,1.5,,,,
0,19,0.5,,,,
0,20,,-0.6,500,300.0,0.25
1,29,0.2,,,,
1,30,,0.4,600,30.0,
"""


def test_keys_are_epoch_means_and_missing_values_stay_missing(tmp_path):
    """Entropy logged twice in epoch 0 reads as its mean 1.0; a key not logged in epoch 1 is None there."""
    (tmp_path / "csv").mkdir()
    (tmp_path / "csv" / "metrics.csv").write_text(LOG)
    run = read_run(tmp_path, ["actor_critic/entropy", "diagnostics/latent_error_step1"])
    first, second = run["curve"]
    assert (first["epoch"], first["env_steps"], first["return"], first["epoch_s"]) == (1, 500, -0.6, 300.0)
    assert first["actor_critic/entropy"] == 1.0 and first["diagnostics/latent_error_step1"] == 0.25
    assert second["actor_critic/entropy"] == 0.2 and second["diagnostics/latent_error_step1"] is None
    assert run["final_mean_return"] is None and run["wall_s"] == 330.0
