"""The extension points of docs/architecture.md: registries, callbacks, open metrics, imports."""

from __future__ import annotations

import ast
import csv
import dataclasses
import os
import subprocess
import sys
import typing
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import ovde
from ovde import Config, ConfigError, registry
from ovde.callbacks import Callback
from ovde.cli import main
from ovde.codec import coerce, field_types
from ovde.config import nested_sections
from ovde.explorers.base import ActionShiftExplorer, ExploreOutput
from ovde.metrics import fixed_columns

PKG = Path(ovde.__file__).parent
TINY = dict(env_id="ovde/GridChaos-v0", total_steps=300, steps_per_epoch=100,
            learning_starts=100, buffer_size=300, batch_size=16, hidden_sizes=(16, 16),
            n_quantiles=4, eval_episodes=1, torch_threads=1)


# -- imports -----------------------------------------------------------------------------------
def test_import_ovde_registers_envs_without_torch():
    code = ("import sys, ovde, gymnasium as gym; assert 'torch' not in sys.modules, "
            "'torch imported'; assert 'ovde/GridChaos-v0' in gym.registry; "
            "import ovde.cli, ovde.commands.train; assert 'torch' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def _module_imports(path: Path, name: str, root: Path) -> set[str]:
    """The package modules ``name`` imports anywhere: at module level and inside functions
    and classes (a deferred import is still a dependency), not in TYPE_CHECKING blocks;
    ``root`` is the folder that holds the package."""
    tree = ast.parse(path.read_text())
    out: set[str] = set()
    top = name.split(".")[0]
    is_pkg = path.name == "__init__.py"

    def is_module(dotted: str) -> bool:
        p = root / dotted.replace(".", "/")
        return p.with_suffix(".py").exists() or p.is_dir()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == top)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = name.split(".")
                parts = parts[: len(parts) - node.level + is_pkg]
                base = ".".join(parts + ([base] if base else []))
            if base.split(".")[0] == top:
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    out.add(sub if is_module(sub) else base)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return out


def find_import_cycle(pkg: Path) -> list[str] | None:
    """A cycle of imports (module- or function-level) inside the package folder ``pkg``, or
    None."""
    graph = {}
    for path in pkg.rglob("*.py"):
        rel = path.relative_to(pkg.parent).with_suffix("")
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        graph[name] = _module_imports(path, name, pkg.parent) - {name}
    state: dict[str, int] = {}

    def walk(node: str, stack: list[str]) -> list[str] | None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := walk(nxt, [*stack, nxt])):
                return found
        state[node] = 2
        return None

    for n in sorted(graph):
        if n not in state and (found := walk(n, [n])):
            return found
    return None


def test_no_import_cycle_in_the_package():
    assert find_import_cycle(PKG) is None, " -> ".join(find_import_cycle(PKG) or [])


def test_the_cycle_finder_finds_a_cycle(tmp_path):
    # A check that cannot fail is no check: two modules that import each other are caught.
    pkg = tmp_path / "ovde"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from ovde.b import x\n")
    (pkg / "b.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                              "    from ovde import c\nx = 1\n")
    (pkg / "c.py").write_text("")
    assert find_import_cycle(pkg) is None  # TYPE_CHECKING imports do not count
    (pkg / "b.py").write_text("from ovde import a\nx = 1\n")
    assert find_import_cycle(pkg) == ["ovde.a", "ovde.b", "ovde.a"]
    # An import inside a function is a dependency too (the back-edge it hides is a cycle).
    (pkg / "b.py").write_text("def f():\n    from ovde.a import y\n    return y\n")
    assert find_import_cycle(pkg) == ["ovde.a", "ovde.b", "ovde.a"]


def test_ovde_train_is_the_function_and_old_module_names_are_gone():
    assert callable(ovde.train) and ovde.train.__module__ == "ovde.runs"
    for gone in ("train", "ovd"):  # the loop module and the math module's old name
        assert not (PKG / f"{gone}.py").exists()
    assert (PKG / "ovd_math.py").exists() and (PKG / "oac_math.py").exists()


def test_comments_cite_no_issue_numbers_or_outside_files():
    for path in PKG.rglob("*.py"):
        text = path.read_text()
        for bad in ("DESIGN.md", "issue 5", "issue #", "../shared", "/work/shared"):
            assert bad not in text, f"{path.relative_to(PKG.parent)} mentions {bad!r}"


# -- registries --------------------------------------------------------------------------------
def test_unknown_names_are_one_line_errors_listing_the_known_ones(capsys):
    with pytest.raises(ValueError, match=r"unknown explorer 'nope'; choose one of oac, ovd, "
                                         r"rnd, sampling"):
        registry.get_component("explorer", "nope")
    with pytest.raises(ValueError, match=r"unknown learner 'nope'; choose one of dsac, sac"):
        registry.get_component("learner", "nope")
    with pytest.raises(ConfigError, match=r"algo='nope': unknown algorithm; choose one of "
                                          r"doac, dsac"):
        Config(algo="nope").validate()
    registry.register_algorithm("test_bad_explorer", "dsac", "no_such_explorer")
    try:
        with pytest.raises(ConfigError, match=r"unknown explorer 'no_such_explorer'; choose "
                                              r"one of oac, ovd, rnd, sampling"):
            ovde.train(Config(algo="test_bad_explorer", **TINY))
        assert main(["train", "--algo", "test_bad_explorer", "--total-steps", "10",
                     "--set", "learning_starts=5", "--set", "batch_size=8"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "unknown explorer 'no_such_explorer'" in err[0]
    finally:
        registry.unregister("algorithm", "test_bad_explorer")


@dataclass(frozen=True)
class ConstantShiftConfig:
    """A test explorer's settings."""

    shift: float = 0.0
    """Added to every component of the pre-tanh mean."""

    def validate(self) -> None:
        if abs(self.shift) > 5:
            raise ConfigError(f"extensions.constant_shift.shift={self.shift!r}: must be "
                              "within [-5, 5]")


class ConstantShiftExplorer(ActionShiftExplorer):
    """mu_E = mu_T + shift: the smallest explorer that uses its settings."""

    name = "constant_shift"

    def __init__(self, config: ConstantShiftConfig) -> None:
        self.config = config
        self.calls = 0

    def behaviour_mean(self, obs, pre_tanh_mean, std, critic):
        self.calls += 1
        shift = torch.full_like(pre_tanh_mean, self.config.shift)
        return ExploreOutput(pre_tanh_mean + shift, {"shift_norm": shift.norm(dim=-1)})


@pytest.fixture()
def constant_shift():
    registry.register_explorer("constant_shift", lambda s, ctx: ConstantShiftExplorer(s),
                               config_key="constant_shift", config_cls=ConstantShiftConfig)
    registry.register_algorithm("dsac_shift", "dsac", "constant_shift")
    yield
    registry.unregister("algorithm", "dsac_shift")
    registry.unregister("explorer", "constant_shift")


def test_a_registered_explorer_trains_end_to_end(constant_shift, tmp_path):
    cfg = Config(algo="dsac_shift", extensions={"constant_shift": {"shift": 0.25}}, **TINY)
    res = ovde.train(cfg, tmp_path / "run")
    # Every non-warm-up step shifts both action components by 0.25: ||shift|| = 0.25 sqrt(2).
    assert [r["shift_norm"] for r in res.metrics[1:]] == pytest.approx([0.25 * 2 ** 0.5] * 2)
    assert np.isnan(res.metrics[0]["shift_norm"])  # epoch 1 is all warm-up
    assert "shift: 0.25" in (tmp_path / "run" / "config.yaml").read_text()
    with pytest.raises(ConfigError, match=r"extensions.constant_shift.shift=9.0: must be"):
        ovde.train(Config(algo="dsac_shift", extensions={"constant_shift": {"shift": 9}},
                          **TINY))
    with pytest.raises(ConfigError, match=r"unknown setting .extensions.constant_shift.scale."):
        ovde.train(Config(algo="dsac_shift", extensions={"constant_shift": {"scale": 1}},
                          **TINY))


class ScratchLearner:
    """A learner written from the ``Learner`` protocol alone, not a subclass of ours: a linear
    Gaussian actor, one scalar critic regressed on the reward, plain SGD."""

    def __init__(self, obs_dim: int, act_dim: int, generator: torch.Generator,
                 poison_after: int | None = None) -> None:
        self.mean_w = torch.zeros(act_dim, obs_dim)
        self.q_w = (0.01 * torch.randn(obs_dim + act_dim, 1, generator=generator)
                    ).requires_grad_(True)
        self.updates = 0
        self.poison_after = poison_after

    def actor(self, obs):
        return obs @ self.mean_w.T, torch.full((obs.shape[0], self.mean_w.shape[0]), 0.5)

    def critic_fn(self, obs, action):
        return (torch.cat([obs, action], dim=-1) @ self.q_w).unsqueeze(1)  # [B, E=1, N=1]

    def update(self, batch):
        loss = ((self.critic_fn(batch.obs, batch.action)[:, 0, 0] - batch.reward) ** 2).mean()
        (g,) = torch.autograd.grad(loss, self.q_w)
        with torch.no_grad():
            self.q_w -= 0.1 * g
            self.updates += 1
            if self.poison_after is not None and self.updates > self.poison_after:
                self.q_w[0, 0] = float("nan")
        return {"critic_loss": loss.detach(), "scratch_updates": torch.tensor(1.0)}

    def named_parameters(self):
        yield "mean_w", self.mean_w
        yield "q_w", self.q_w.detach()

    def state_dict(self):
        return {"mean_w": self.mean_w.clone(), "q_w": self.q_w.detach().clone(),
                "updates": self.updates}

    def load_state_dict(self, state):
        self.mean_w.copy_(state["mean_w"])
        with torch.no_grad():
            self.q_w.copy_(state["q_w"])
        self.updates = int(state["updates"])


@pytest.fixture()
def scratch_learner():
    from ovde.learners.protocol import Learner

    built: list[ScratchLearner] = []

    def factory(config, ctx):
        learner = ScratchLearner(ctx.obs_dim, ctx.act_dim, ctx.generator,
                                 config.extensions.get("scratch", {}).get("poison_after"))
        assert isinstance(learner, Learner) and not isinstance(learner, torch.nn.Module)
        built.append(learner)
        return learner

    registry.register_learner("scratch", factory, columns=("critic_loss",))
    registry.register_algorithm("scratch_sampling", "scratch", "sampling")
    yield built
    registry.unregister("algorithm", "scratch_sampling")
    registry.unregister("learner", "scratch")


def test_a_learner_written_from_the_protocol_trains_end_to_end(scratch_learner, tmp_path):
    res = ovde.train(Config(algo="scratch_sampling", **TINY), tmp_path / "run")
    # 300 steps, updates from step 101 on (learning_starts 100): 200 updates, all finite.
    assert scratch_learner[0].updates == 200 and len(res.metrics) == 3
    assert np.isnan(res.metrics[0]["critic_loss"]) and np.isfinite(res.metrics[2]["critic_loss"])
    assert [r["scratch_updates"] for r in res.metrics[1:]] == [1.0, 1.0]
    assert (tmp_path / "run" / "summary.json").exists()


def test_the_nonfinite_guard_checks_a_protocol_learners_parameters(scratch_learner, tmp_path):
    from ovde.errors import NonFiniteError

    # The loss of the update that poisons q_w is still finite: only the parameter check of
    # epoch 2 (env steps 101-200) can see it.
    cfg = Config(algo="scratch_sampling", extensions={"scratch": {"poison_after": 99}}, **TINY)
    with pytest.raises(NonFiniteError, match=r"non-finite parameter q_w in epoch 2 \(env "
                                             r"steps 101-200\)"):
        ovde.train(cfg, tmp_path / "run")


def test_registering_a_name_twice_differently_is_an_error(constant_shift):
    with pytest.raises(ValueError, match="already registered"):
        registry.register_explorer("constant_shift", lambda s, ctx: None)
    with pytest.raises(ValueError, match="already registered"):
        registry.register_algorithm("dsac", "sac", "sampling")


def test_docs_config_lists_every_algorithm_and_component():
    text = (PKG.parent / "docs" / "config.md").read_text()
    for name in ovde.ALGORITHMS:
        assert f"| `{name}` |" in text
    readme = (PKG.parent / "README.md").read_text()
    for name in ovde.ALGORITHMS:
        assert f"`{name}`" in readme, name


# -- callbacks and open metrics ----------------------------------------------------------------
class Recorder(Callback):
    def __init__(self) -> None:
        self.events: list[str] = []

    def on_run_start(self, trainer, run_dir):
        self.events.append("run_start")

    def on_step(self, trainer, step):
        self.events.append("step")
        trainer.record("my_metric", float(trainer.env_steps))

    def on_evaluation(self, trainer, evaluation):
        self.events.append(f"evaluation({len(evaluation.returns)})")

    def on_epoch_end(self, trainer, row):
        self.events.append(f"epoch_end({int(row['epoch'])})")

    def on_run_end(self, trainer):
        self.events.append("run_end")

    def close(self):
        self.events.append("close")


def test_a_callback_sees_every_event_in_order_and_its_metric_is_a_column(tmp_path):
    rec = Recorder()
    ovde.train(Config(algo="dsac", **TINY), tmp_path / "run", callbacks=[rec])
    expected = ["run_start"]
    for epoch in (1, 2, 3):
        expected += ["step"] * 100 + ["evaluation(1)", f"epoch_end({epoch})"]
    assert rec.events == [*expected, "run_end", "close"]
    with (tmp_path / "run" / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    cols = list(rows[0])
    assert cols[:len(fixed_columns())] == list(fixed_columns())
    # Extra columns follow in sorted order: the learner's two, then the callback's.
    assert cols[len(fixed_columns()):] == ["entropy_coef_loss", "my_metric",
                                                       "q_mean"]
    # my_metric is the mean of env_steps after each step: (1 + ... + 100) / 100 = 50.5 in
    # epoch 1, 150.5 in epoch 2, 250.5 in epoch 3.
    assert [float(r["my_metric"]) for r in rows] == [50.5, 150.5, 250.5]
    assert float(rows[0]["q_mean"]) != float(rows[0]["q_mean"])  # nan: no update in warm-up
    assert np.isfinite(float(rows[1]["q_mean"]))


def test_callbacks_must_be_callbacks():
    with pytest.raises(TypeError, match="ovde.callbacks.Callback"):
        ovde.train(Config(algo="dsac", **TINY), callbacks=[lambda *a: None])


def test_state_visits_work_for_any_env_through_the_wrapper(tmp_path):
    from ovde.envs.wrappers import PositionObservation

    def make(**kw):
        return PositionObservation(gym.make("Pendulum-v1", **kw), dims=(0, 1),
                                   bounds=((-1.0, 1.0), (-1.0, 1.0)))

    gym.register("test/PendulumPosition-v0", entry_point=make, max_episode_steps=200)
    try:
        ovde.train(Config(algo="sac", **{**TINY, "env_id": "test/PendulumPosition-v0"}),
                   tmp_path / "run")
        counts = np.load(tmp_path / "run" / "state_visits.npy")
        assert counts.shape == (50, 50) and counts.sum() == 300
        # (cos th, sin th) lies on the unit circle: no visit near the centre.
        assert counts[20:30, 20:30].sum() == 0
    finally:
        del gym.registry["test/PendulumPosition-v0"]
    with pytest.raises(ValueError, match="dims must be two indices"):
        PositionObservation(gym.make("Pendulum-v1"), dims=(0, 7))


# -- config coercion ---------------------------------------------------------------------------
def test_coercion_handles_every_field_annotation():
    classes = [Config, *nested_sections().values()]
    for cls in classes:
        for f in dataclasses.fields(cls):
            typ = field_types(cls)[f.name]
            if dataclasses.is_dataclass(typ):
                continue
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            if isinstance(default, tuple):
                default = list(default)
            # The field's own default always passes (coercion knows every annotation).
            coerce(f"{cls.__name__}.{f.name}", typ, default)


def test_coercion_by_real_types():
    assert coerce("x", float | None, None) is None
    with pytest.raises(ConfigError, match=r"x='abc': expected float or null"):
        coerce("x", float | None, "abc")
    assert coerce("x", float | str, 2) == 2.0 and coerce("x", float | str, "auto") == "auto"
    with pytest.raises(ConfigError, match="expected float or str"):
        coerce("x", float | str, True)
    assert coerce("x", tuple[int, ...], 64) == (64,)
    with pytest.raises(ConfigError, match="expected a list of int"):
        coerce("x", tuple[int, ...], [64, "a"])
    with pytest.raises(ConfigError, match="must be 'gaussian' or 'quantile'"):
        coerce("ovd.z_pi", typing.Literal["gaussian", "quantile"], "gauss")
    with pytest.raises(ConfigError, match="must be finite"):
        coerce("x", float, float("inf"))
    with pytest.raises(TypeError, match="unsupported annotation"):
        coerce("x", set[int], {1})


def test_the_extending_guide_runs_as_written():
    # docs/extending.md's code blocks, executed as they stand: the explorer, its registration,
    # and the training call.
    text = (PKG.parent / "docs" / "extending.md").read_text()
    blocks = [b.split("```", 1)[0] for b in text.split("```python\n")[1:]]
    assert len(blocks) == 2
    ns: dict = {}
    try:
        exec(compile(blocks[0], "extending.md", "exec"), ns)
        assert "dsac_shift" in ovde.ALGORITHMS
        exec(compile(blocks[1].replace("print(", "shown = ("), "extending.md", "exec"), ns)
        assert ns["shown"] == pytest.approx(0.25 * 2 ** 0.5)
    finally:
        registry.unregister("algorithm", "dsac_shift")
        registry.unregister("explorer", "constant_shift")


# -- plugins -----------------------------------------------------------------------------------
PLUGIN = '''"""A tiny ovde plugin: one explorer and one algorithm, registered on import."""
import ovde


def _build(settings, ctx):
    from ovde.explorers.sampling import SamplingExplorer

    return SamplingExplorer()


ovde.register_explorer("demo_sampling", _build, columns=("demo_column",),
                       description="a ~ pi_T, from a plugin")
ovde.register_algorithm("demo_dsac", "dsac", "demo_sampling", description="a plugin's algorithm")
'''


def _install_plugin(target: Path, entry_points: str) -> None:
    """What ``pip install`` leaves in a target folder: the package and a dist-info whose
    entry_points.txt importlib.metadata reads. Nothing outside ``target`` is touched."""
    (target / "ovde_demo_plugin").mkdir(parents=True)
    (target / "ovde_demo_plugin" / "__init__.py").write_text(PLUGIN)
    info = target / "ovde_demo_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: ovde-demo-plugin\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text(entry_points)


def test_a_plugin_package_reaches_the_cli_through_its_entry_point(tmp_path):
    site = tmp_path / "site"
    _install_plugin(site, "[ovde.plugins]\ndemo = ovde_demo_plugin\n")
    env = {**os.environ, "PYTHONPATH": f"{site}{os.pathsep}{PKG.parent}"}
    run_dir = tmp_path / "run"
    sets = [a for k, v in TINY.items() if k not in ("env_id", "hidden_sizes")
            for a in ("--set", f"{k}={v}")]
    proc = subprocess.run([sys.executable, "-m", "ovde.cli", "train", "--algo", "demo_dsac",
                           "--env", TINY["env_id"], "--set", "hidden_sizes=[16,16]", *sets,
                           "--run-dir", str(run_dir)],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    with (run_dir / "metrics.csv").open() as fh:
        header = next(csv.reader(fh))
    # The plugin's declared column follows the built-in ones.
    assert header[:len(fixed_columns()) + 1] == [*fixed_columns(), "demo_column"]
    assert "algo: demo_dsac" in (run_dir / "config.yaml").read_text()
    # ovde is importable without the plugin loaded, and a broken one is a warning, not a crash.
    (site / "ovde_demo_plugin-0.1.dist-info" / "entry_points.txt").write_text(
        "[ovde.plugins]\nbroken = no_such_module_xyz\ndemo = ovde_demo_plugin\n")
    code = ("import sys, ovde; from ovde import registry; assert not registry._plugins_loaded; "
            "assert 'demo_dsac' in ovde.ALGORITHMS; print(registry._plugins_loaded)")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "True", proc.stderr
    assert "ovde plugin 'broken' (no_such_module_xyz) failed to load" in proc.stderr
