"""Command line of the learned proposer: ``forceplan train``, ``forceplan evaluate`` and
``forceplan bench proposer`` (:func:`bench_proposer`; the lead wires it under ``bench``).

Also runnable alone: ``python -m forceplan.training.cli train --config configs/training.yaml --out DIR``.
"""

from __future__ import annotations

import argparse
import logging
import sys

from forceplan.planner.argtypes import float_range, int_range, positive_int, seed
from forceplan.planner.dispatch import add_dispatch_arguments, options_from_args
from forceplan.planner.errors import ForceplanError

log = logging.getLogger(__name__)


def _train(args: argparse.Namespace) -> int:
    from forceplan.training.candidates import (
        is_selector_config,
        load_selector_config,
        train_selector,
    )

    if is_selector_config(args.config):
        if args.resume is not None:
            raise ForceplanError("--resume continues a proposer; the candidate selector has none")
        scfg = load_selector_config(args.config).with_overrides(seed=args.seed, steps=args.steps)
        r = train_selector(scfg, args.out, pretrain=args.pretrain)
        print(f"trained in {r.seconds:.1f} s ({r.timesteps} PPO steps): {r.checkpoint}")
        return 0
    if args.pretrain is not None:
        raise ForceplanError(
            "--pretrain clones expert episodes into the candidate selector; give it with "
            "--config configs/training_candidates.yaml"
        )
    from forceplan.training.config import load_config
    from forceplan.training.train import train

    cfg = load_config(args.config).with_overrides(seed=args.seed, steps=args.steps)
    r = train(cfg, args.out, resume=args.resume)
    print(f"trained in {r.seconds:.1f} s ({r.timesteps} PPO steps): {r.checkpoint}")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    if args.selector:
        from forceplan.training.evaluate_candidates import evaluate_selectors, parse_selectors

        if args.policy is not None:
            raise ForceplanError("--policy (a -v0 proposer) and --selector exclude each other")
        print(
            evaluate_selectors(
                parse_selectors(args.selector),
                args.tasks,
                args.seed,
                args.out,
                categories=args.categories,
                dispatch=options_from_args(args),
                first=args.first,
            )
        )
        return 0
    from forceplan.training.evaluate import evaluate

    s = evaluate(
        args.policy,
        args.tasks,
        args.seed,
        args.out,
        categories=args.categories,
        dispatch=options_from_args(args),
        first=args.first,
    )
    print(s)
    return 0


def add_bench_proposer_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``forceplan bench proposer`` (for the lead's ``bench`` parser)."""
    p.add_argument("--tasks", type=positive_int, default=5, help="tasks per category (default 5)")
    p.add_argument("--seed", type=seed, default=1_000_000, help="first held-out task seed")
    p.add_argument("--out", required=True, help="output folder (results.json, summary.md)")
    p.add_argument(
        "--policy",
        default=None,
        help="proposer checkpoint (default: policies/checkpoints/proposer_offline.zip)",
    )
    p.add_argument(
        "--samples",
        type=positive_int,
        default=None,
        help="uniform min-regrasp samples (default: configs)",
    )
    p.add_argument(
        "--learned-samples",
        type=positive_int,
        default=None,
        help="samples of the learned-seeded min-regrasp (default: samples / 5)",
    )
    p.add_argument(
        "--mix",
        type=float_range(0.0, 1.0, lo_open=False),
        default=0.2,
        help="fraction of uniform samples with the learned proposer",
    )
    p.add_argument(
        "--categories", nargs="+", default=None, help="task categories (default: the box ones)"
    )
    p.add_argument(
        "--temperature",
        type=float_range(0.0, 100.0),
        default=1.0,
        help="proposal softmax temperature of the learned sampler (default 1.0)",
    )
    p.add_argument(
        "--mode",
        choices=("candidates", "plan", "sample", "rank"),
        default=None,
        help="learned proposals: candidates (predicted cheapest sequences over every "
        "candidate; default with a pair head), plan (the same over the listed slot pairs; "
        "default without), sample (per-force draws) or rank (greedy predicted coverage)",
    )
    add_dispatch_arguments(p)


def bench_proposer(args: argparse.Namespace) -> int:
    """``forceplan bench proposer``: min-regrasp seeded by the learned proposer vs uniform."""
    from forceplan.training.bench import bench_proposer as run

    s = run(
        policy=getattr(args, "policy", None),
        tasks=args.tasks,
        seed=args.seed,
        out=args.out,
        samples=getattr(args, "samples", None),
        learned_samples=getattr(args, "learned_samples", None),
        mix=getattr(args, "mix", 0.2),
        categories=getattr(args, "categories", None),
        temperature=getattr(args, "temperature", 1.0),
        mode=getattr(args, "mode", None),
        dispatch=options_from_args(args),
    )
    print(s)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``train`` and ``evaluate`` to a ``forceplan`` subparsers object (each sets ``func``)."""
    from forceplan.training.config import DEFAULT_CONFIG

    t = subparsers.add_parser(
        "train",
        help="train the learned grasp proposer or the candidate selector (MaskablePPO)",
        description="configs/training.yaml: the proposer (supervised stability head, then "
        "MaskablePPO on forceplan/BaxterForceSequence-v0); configs/training_candidates.yaml: "
        "the online candidate selector (optional behaviour cloning, then MaskablePPO on -v3).",
    )
    t.add_argument(
        "--config",
        default=str(DEFAULT_CONFIG),
        help="training YAML (default configs/training.yaml)",
    )
    t.add_argument("--out", required=True, help="output folder: proposer.zip, logs, checkpoints/")
    t.add_argument("--seed", type=seed, default=None, help="override the config's seed")
    t.add_argument("--steps", type=positive_int, default=None, help="override ppo.total_timesteps")
    t.add_argument("--resume", default=None, help="checkpoint to continue PPO from")
    t.add_argument(
        "--pretrain",
        default=None,
        metavar="DIR",
        help="candidate selector: behaviour-clone the expert episodes of this Minari dataset "
        "folder before PPO (forceplan dataset --env forceplan/BaxterForceSequence-v3)",
    )
    t.set_defaults(func=_train)
    e = subparsers.add_parser(
        "evaluate",
        help="learned selector vs greedy, min-regrasp and random",
        description="Online selection on the environment's test split (tasks --first .. "
        "--first + --tasks - 1 of every category).",
    )
    e.add_argument(
        "--policy", default=None, help="checkpoint (default policies/checkpoints/proposer.zip)"
    )
    e.add_argument(
        "--selector",
        action="append",
        default=[],
        metavar="NAME=CKPT",
        help="a candidate-selector checkpoint (forceplan train --config "
        "configs/training_candidates.yaml), or NAME alone for the shipped selector; "
        "repeatable: play them on the test split of -v3 beside the ranked, untrained, greedy "
        "and min-regrasp rows",
    )
    e.add_argument("--tasks", type=positive_int, default=10, help="tasks per category (default 10)")
    e.add_argument(
        "--first",
        type=int_range(0, 9999),
        default=0,
        help="index of the first test task (default 0; the test split has 10,000 per category)",
    )
    e.add_argument(
        "--seed", type=seed, default=0, help="seed of greedy's and random's tie-breaks (default 0)"
    )
    e.add_argument(
        "--out", required=True, help="output folder: results.json, summary.md, selectors.png"
    )
    e.add_argument(
        "--categories", nargs="+", default=None, help="task categories (default: the policy's)"
    )
    add_dispatch_arguments(e)
    e.set_defaults(func=_evaluate)
    register_dataset(subparsers)


def _dataset(args: argparse.Namespace) -> int:
    try:
        import minari  # noqa: F401

        from forceplan.envs.dataset import write_dataset
    except ImportError as e:
        raise ForceplanError(
            f"forceplan dataset needs Minari ({e}); install it: pip install 'forceplan[data]'"
        ) from e
    dataset_id = write_dataset(
        args.planner, args.episodes, args.out, seed=args.seed, env_id=args.env
    )
    print(
        f"{args.episodes} {args.planner} episodes: dataset {dataset_id} in {args.out}\n"
        f"load it with MINARI_DATASETS_PATH={args.out} and minari.load_dataset({dataset_id!r})"
    )
    return 0


def register_dataset(subparsers: argparse._SubParsersAction) -> None:
    """Add ``dataset`` (expert episodes as a Minari dataset) to a subparsers object."""
    d = subparsers.add_parser(
        "dataset",
        help="expert episodes of the environment as a Minari dataset",
        description="Train-split episodes of forceplan/BaxterForceSequence-v0 (pair ids as "
        "actions; --env for the ranked-candidates version) played by an expert, written as a "
        "Minari dataset with the environment's spec.",
    )
    from forceplan.envs.registration import ENV_ID, ENV_ID_V0

    d.add_argument(
        "--env",
        choices=(ENV_ID_V0, ENV_ID),
        default=ENV_ID_V0,
        help=f"environment of the episodes (default {ENV_ID_V0}; {ENV_ID}: the expert "
        "chooses among the ranked candidates)",
    )
    d.add_argument("--planner", choices=("min-regrasp", "greedy"), default="min-regrasp")
    d.add_argument("--episodes", type=positive_int, default=100)
    d.add_argument("--seed", type=seed, default=0, help="seed of the first episode's reset")
    d.add_argument("--out", required=True, help="new (or empty) folder for the dataset")
    d.set_defaults(func=_dataset)


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point (``python -m forceplan.training.cli``)."""
    parser = argparse.ArgumentParser(prog="python -m forceplan.training.cli")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    b = sub.add_parser("bench-proposer", help="forceplan bench proposer")
    add_bench_proposer_arguments(b)
    b.set_defaults(func=bench_proposer)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    logging.getLogger("forceplan.planner").setLevel(logging.WARNING)
    try:
        return int(args.func(args))
    except ForceplanError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
