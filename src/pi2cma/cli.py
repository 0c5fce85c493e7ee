"""The ``pi2cma`` command line (DESIGN.md "CLI contract").

Exit codes: 0 success; 2 bad usage or configuration (one line on stderr, no traceback);
1 a failure while running (one line on stderr; ``PI2CMA_DEBUG=1`` shows the traceback).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from .experiments.toml_io import ConfigError


class UsageError(Exception):
    """Bad command-line usage (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}")


def _add_run_options(parser: argparse.ArgumentParser, sessions: int, updates: int) -> None:
    parser.add_argument("--sessions", type=int, default=None, help=f"sessions (default {sessions})")
    parser.add_argument("--updates", type=int, default=None, help=f"updates (default {updates})")
    parser.add_argument("--seed", type=int, default=None, help="root seed (default 0)")
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pi2cma", description="Policy improvement with adaptive exploration.")
    commands = parser.add_subparsers(dest="command", parser_class=_Parser)
    commands.required = True

    reproduce = commands.add_parser("reproduce", help="reproduce an experiment of the paper")
    experiments = reproduce.add_subparsers(dest="experiment", parser_class=_Parser)
    experiments.required = True
    reaching = experiments.add_parser("reaching", help="Sections 4.2 and 5, Figures 5–8")
    _add_run_options(reaching, 10, 300)
    reaching.add_argument(
        "--config",
        default="paper",
        help="'paper' (default), 'literal', or a TOML file",
    )
    tball = experiments.add_parser("tball", help="Section 4.1, Figure 3 (MuJoCo)")
    _add_run_options(tball, 10, 40)
    tball.add_argument("--config", default="paper", help="'paper' (default) or a TOML file")
    sensitivity = experiments.add_parser("sensitivity", help="Section 5.1, Figure 8")
    sensitivity.add_argument("--out", type=Path, default=Path("results"), help="output folder")

    run = commands.add_parser("run", help="run any experiment from a TOML configuration")
    run.add_argument("--config", required=True, type=Path, help="experiment TOML file")
    _add_run_options(run, 10, 100)

    plot = commands.add_parser("plot", help="re-draw the figures of a result folder")
    plot.add_argument("results_dir", type=Path, help="a folder written by reproduce/run")
    return parser


def _override(args: argparse.Namespace) -> dict[str, int | None]:
    values = {"sessions": args.sessions, "updates": args.updates, "seed": args.seed}
    for key, value in values.items():
        if value is not None and value < (0 if key == "seed" else 1):
            raise UsageError(f"pi2cma: --{key} must be >= {0 if key == 'seed' else 1}, got {value}")
    return values


def _reproduce_reaching(args: argparse.Namespace) -> int:
    from .experiments.config import load_config
    from .experiments.reaching import run_reaching

    config = load_config(args.config, experiment="reaching").with_overrides(**_override(args))
    out_dir = run_reaching(config, args.out, progress=not args.quiet, figures=not args.no_figures)
    _report(out_dir)
    return 0


def _reproduce_tball(args: argparse.Namespace) -> int:
    from .experiments.config import load_config
    from .experiments.tball import run_tball

    config = load_config(args.config, experiment="tball").with_overrides(**_override(args))
    out_dir = run_tball(config, args.out, progress=not args.quiet, figures=not args.no_figures)
    _report(out_dir)
    return 0


def _reproduce_sensitivity(args: argparse.Namespace) -> int:
    from .experiments.sensitivity import run_sensitivity

    _report(run_sensitivity(args.out))
    return 0


def _run(args: argparse.Namespace) -> int:
    from .experiments.config import load_config
    from .experiments.dispatch import run_experiment

    config = load_config(args.config).with_overrides(**_override(args))
    out_dir = run_experiment(config, args.out, progress=not args.quiet, figures=not args.no_figures)
    _report(out_dir)
    return 0


def _plot(args: argparse.Namespace) -> int:
    from .experiments.dispatch import replot

    for path in replot(args.results_dir):
        print(path)
    return 0


def _report(out_dir: Path) -> None:
    import json

    summary_file = out_dir / "summary.json"
    print(f"results written to {out_dir}")
    if summary_file.is_file():
        summary = json.loads(summary_file.read_text(encoding="utf-8"))
        for claim in summary.get("claims", []):
            mark = {True: "PASS", False: "FAIL", None: "n/a "}[claim["passed"]]
            print(f"  [{mark}] {claim['name']}: measured {claim['measured']}")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pi2cma`` console script; returns the exit code."""
    try:
        args = build_parser().parse_args(argv)
        if args.command == "reproduce" and args.experiment == "reaching":
            return _reproduce_reaching(args)
        if args.command == "reproduce" and args.experiment == "tball":
            return _reproduce_tball(args)
        if args.command == "reproduce" and args.experiment == "sensitivity":
            return _reproduce_sensitivity(args)
        if args.command == "run":
            return _run(args)
        if args.command == "plot":
            return _plot(args)
        raise UsageError(f"pi2cma: unknown command {args.command!r}")
    except (UsageError, ConfigError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as error:
        if os.environ.get("PI2CMA_DEBUG"):
            raise
        print(f"error: {type(error).__name__}: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
