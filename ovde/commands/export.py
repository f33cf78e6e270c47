"""``ovde export RUN_DIR --format torchscript|onnx --out FILE``: a trained run's deterministic
policy as a file that loads without ovde (docs/use.md).

Nothing heavy is imported at module level: torch is imported in ``main``.
"""

from __future__ import annotations

import argparse

FORMATS = ("torchscript", "onnx")

_EPILOG = """\
examples:
  ovde export runs/quickstart --out policy.pt                    # TorchScript
  ovde export runs/gc --checkpoint 134900 --format onnx --out policy.onnx

the file maps observations obs [B, O] (float32) to the deterministic action tanh(mu_T(obs))
in the env's own units [B, A] (float32), for any batch size B:
  torch.jit.load("policy.pt")(obs)
  onnxruntime.InferenceSession("policy.onnx").run(None, {"obs": obs})[0]
onnx needs the export extra: pip install 'ovde[export]'.
"""


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "export", help="write a run's deterministic policy as TorchScript or ONNX",
        description="Write the deterministic policy of a run's checkpoint, scaled to the env's "
                    "action box, as a file that plain torch or onnxruntime loads.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run directory (ovde train --run-dir)")
    p.add_argument("--format", default="torchscript", metavar="F",
                   help="torchscript or onnx (default: torchscript)")
    p.add_argument("--out", required=True, metavar="FILE", help="the file to write")
    p.add_argument("--checkpoint", type=int, default=None, metavar="STEP",
                   help="the checkpoint written at this env step: the newest or a kept one "
                        "(default: the newest)")


def main(args: argparse.Namespace) -> int:
    import ovde
    from ovde.agent import export
    from ovde.analysis.tables import check_choice

    check_choice("--format", args.format, FORMATS)
    agent = ovde.load(args.run_dir, checkpoint=args.checkpoint)
    path = export(agent, args.out, args.format)
    print(f"wrote {path} ({args.format}: obs [B, {agent.obs_dim}] float32 -> action "
          f"[B, {agent.act_dim}] in {agent.env_id}'s units; {agent.config.algo}, env step "
          f"{agent.step})")
    return 0
