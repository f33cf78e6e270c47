"""``ovde eval`` (a table of returns and a video) and ``ovde export`` (TorchScript and ONNX
files that give ``predict``'s actions) end to end (docs/use.md)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from helpers import one_error_line

import ovde
from ovde.cli import main

TINY = dict(algo="ovde_g", env_id="ovde/GridChaos-v0", total_steps=200, steps_per_epoch=100,
            learning_starts=50, batch_size=16, buffer_size=500, hidden_sizes=(8, 8),
            n_quantiles=4, eval_episodes=1, torch_threads=1, seed=1,
            env_kwargs={"max_steps": 15})


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    path = tmp_path_factory.mktemp("eval") / "run"
    ovde.train(ovde.Config(**TINY), path)  # type: ignore[arg-type]
    return path


def test_eval_prints_the_table_and_writes_a_video_of_every_step(run, tmp_path, capsys):
    import imageio.v2 as imageio

    video = tmp_path / "play.mp4"
    assert main(["eval", str(run), "--episodes", "3", "--seed", "4", "--video", str(video),
                 "--video-episodes", "2"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "ovde_g on ovde/GridChaos-v0, seed 1, env step 200 (epoch 2)" in out[0]
    assert out[1] == "| episodes | mean | std | min | max | mean length | goal rate |"
    # the same episodes from Python: the table's numbers are theirs
    res = ovde.load(run).evaluate(3, seed=4)
    s = res.summary()
    assert out[3] == (f"| 3 | {s['mean']:.2f} | {s['std']:.2f} | {s['min']:.2f} | "
                      f"{s['max']:.2f} | {s['mean_length']:.2f} | {s['goal_rate']:.2f} |")
    reader = imageio.get_reader(video)
    try:
        frames = reader.count_frames()
        first = reader.get_data(0)
    finally:
        reader.close()
    assert frames == int(res.lengths[:2].sum())  # one frame per env step of 2 episodes
    assert first.shape == (256, 256, 3) and first.std() > 10  # an image, not a blank


def test_eval_gif_and_env_kwargs(run, tmp_path, capsys):
    import imageio.v3 as iio

    gif = tmp_path / "play.gif"
    assert main(["eval", str(run), "--episodes", "1", "--env-kwargs", "max_steps=6",
                 "--video", str(gif)]) == 0
    out = capsys.readouterr().out
    assert "env_kwargs {'max_steps': 6}" in out and "| 1 |" in out
    frames = iio.imread(gif, index=None)
    assert 1 <= frames.shape[0] <= 6 and frames.shape[1:] == (256, 256, 3)


@pytest.mark.parametrize("argv, needles", [
    (["eval", "{tmp}/none"], ["no such run directory"]),
    (["eval", "{run}", "--checkpoint", "150"], ["no checkpoint at env step 150", "200"]),
    (["eval", "{run}", "--env-kwargs", "noise"], ["--env-kwargs 'noise': expected KEY=VALUE"]),
    (["eval", "{run}", "--env-kwargs", "bogus=1"], ["env_kwargs", "bogus"]),
    (["eval", "{run}", "--video", "{tmp}/v.webm"], ["must end in .mp4 or .gif"]),
    (["eval", "{run}", "--episodes", "0"], ["--episodes 0: must be >= 1"]),
    (["export", "{run}", "--format", "tflite", "--out", "{tmp}/p"], ["choose one of"]),
])
def test_bad_input_is_one_line(run, tmp_path, capsys, argv, needles):
    argv = [a.format(tmp=tmp_path, run=run) for a in argv]
    assert main(argv) == 2
    one_error_line(capsys.readouterr().err, *needles)


def test_torchscript_export_gives_predicts_actions(run, tmp_path, capsys):
    out = tmp_path / "policy.pt"
    assert main(["export", str(run), "--out", str(out)]) == 0
    assert "obs [B, 2] float32 -> action [B, 2]" in capsys.readouterr().out
    agent = ovde.load(run)
    obs = np.random.default_rng(0).uniform(-1, 1, (9, 2)).astype(np.float32)
    policy = torch.jit.load(str(out))  # plain torch: no ovde class is needed to load it
    got = policy(torch.from_numpy(obs)).numpy()
    np.testing.assert_allclose(got, agent.predict(obs)[0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(policy(torch.from_numpy(obs[:1])).numpy()[0],
                               agent.predict(obs[0])[0], rtol=0, atol=1e-6)


def test_onnx_export_gives_predicts_actions(run, tmp_path):
    ort = pytest.importorskip("onnxruntime")
    pytest.importorskip("onnxscript")
    out = tmp_path / "policy.onnx"
    assert main(["export", str(run), "--format", "onnx", "--out", str(out)]) == 0
    agent = ovde.load(run)
    obs = np.random.default_rng(1).uniform(-1, 1, (5, 2)).astype(np.float32)
    session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    for batch in (obs, obs[:1]):
        got = session.run(None, {"obs": batch})[0]
        np.testing.assert_allclose(got, agent.predict(batch)[0], rtol=0, atol=1e-6)
