"""``sb3-edsac evaluate``: the behaviour-evaluation protocol from the command line.

Examples::

    sb3-edsac evaluate --policy edsac=runs/edsac.zip --policy rule --episodes 100 --duration 100 --out results/eval
    sb3-edsac evaluate --env edsac/SumoHighway-v0 --policy rule --policy random --episodes 5 --disturbance --video mp4

Each ``--policy`` is ``[NAME=]SPEC`` with SPEC a saved ``.zip`` or one of ``rule`` (the env's rule-based driver:
IDM+MOBIL on ``edsac/Highway-v0``, SUMO's Krauss+SL2015 on ``edsac/SumoHighway-v0``), ``idm``, ``sumo``, ``random``,
``zero``. Writes the CSV tables, ``summary.md``, the figures and optionally a video into ``--out`` and prints the paths.
While it runs, each policy reports ``[evaluate] <name>: <done>/<total> episodes, <elapsed> s, ETA <eta> s`` on stderr
(at most one line per 5 s, plus its first and last episode); ``--quiet`` turns these lines off.
``--critic-candidates K [--critic-risk k] [--critic-spread s] [--critic-danger-below v]`` lets each learned DSAC /
E-DSAC policy choose its action among the deterministic one and ``K - 1`` draws of its actor (std x s) by its
critic's ``min_i (mu_i - k sigma_i)``, optionally only where its own action scores below v
(:mod:`sb3_edsac.dsac.action_selection`; not in the paper, off by default); the rule-based policies are unchanged.
``--driver-kwargs JSON`` gives the ``idm`` policies other settings (:mod:`sb3_edsac.harness.driver_options`, e.g.
``'{"max_braking_imposed": 4.0}'``), noted in ``summary.md``. ``--shield [--shield-kwargs JSON]`` drives each
learned policy through the rule-based safety shield (:mod:`edsac_envs.shield`: lane-line crossings held back where
they would break the 3 s rule, leave the road or enter an unsafe gap, and IDM's braking where the leader demands it;
not in the paper, off by default); the rule-based policies are unchanged, and a shielded policy's default name is its
own with ``+shield``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from edsac_envs.drivers import DRIVER_SETTINGS
from edsac_envs.shield import SHIELD_SETTINGS, SafetyShield

from sb3_edsac.dsac.action_selection import CriticSelection
from sb3_edsac.harness.driver_options import IDMDriverSpec, parse_driver_kwargs
from sb3_edsac.harness.evaluation.plots import plot_all
from sb3_edsac.harness.evaluation.policies import critic_guided, policy_label, shielded
from sb3_edsac.harness.evaluation.protocol import (
    PAPER_TEST_SPEED_KMH,
    PROGRESS_EVERY_S,
    DisturbanceConfig,
    EvalConfig,
    evaluate_policy_protocol,
)
from sb3_edsac.harness.evaluation.report import write_tables
from sb3_edsac.harness.evaluation.video import record_video
from sb3_edsac.validation import json_object, numeric_settings

__all__ = ["build_parser", "main", "run_evaluation"]


def _positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (the error names the value)."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text!r}")
    return value


def _settings_option(p: argparse.ArgumentParser, flag: str, owner: str, example: str, keys: tuple[str, ...]) -> None:
    """Add ``flag``, a JSON object of named numeric settings (validated later by
    :func:`~sb3_edsac.validation.numeric_settings`).

    :param p: the parser
    :param flag: the option, e.g. ``--driver-kwargs``
    :param owner: what the settings are for, in the help
    :param example: an example object
    :param keys: the accepted keys
    """
    p.add_argument(
        flag, default=None, help=f"settings of {owner} as a JSON object, e.g. '{example}' (keys: {', '.join(keys)})"
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``sb3-edsac evaluate``."""
    p = argparse.ArgumentParser(
        prog="sb3-edsac evaluate",
        description="Driving-behaviour evaluation (paper Sec. IV-D).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument(
        "--policy",
        action="append",
        required=True,
        metavar="[NAME=]SPEC",
        help="policy to evaluate (repeatable): a .zip, rule, idm, sumo, random or zero",
    )
    p.add_argument("--algo", default=None, help="algorithm of the zips (default: detected from the zip)")
    p.add_argument("--env", default="edsac/Highway-v0", help="env id (edsac/Highway-v0 or edsac/SumoHighway-v0)")
    p.add_argument("--env-config", default=None, help="env config overrides as JSON (or @file.json)")
    p.add_argument("--episodes", type=int, default=100, help="episodes per policy")
    p.add_argument("--duration", type=float, default=100.0, help="episode length (s)")
    p.add_argument("--start-lane", default="0", help="start lane (0 = rightmost) or 'random'")
    p.add_argument("--seed", type=int, default=0, help="seed of episode 0 (episode i uses seed + i)")
    p.add_argument(
        "--lane-change-window", type=float, default=0.0, help="before/after lane-change window (s); 0 = the adjacent steps"
    )
    p.add_argument("--disturbance", action="store_true", help="also run steering disturbances (paper Fig. 11)")
    p.add_argument("--disturbance-angles", type=float, nargs="+", default=[-50.0, -35.0], help="held wheel angles (deg)")
    p.add_argument("--disturbance-start", type=float, default=5.0, help="onset (s after reset)")
    p.add_argument("--disturbance-duration", type=float, default=1.0, help="hold time (s)")
    p.add_argument("--disturbance-episode", type=float, default=20.0, help="disturbance episode length (s)")
    p.add_argument("--disturbance-lane", type=int, default=1, help="start lane of the disturbance episodes")
    p.add_argument(
        "--disturbance-speed",
        type=float,
        default=PAPER_TEST_SPEED_KMH,
        help="lateral control only: start at and hold this speed (km/h; the paper's real-vehicle test: 20)",
    )
    p.add_argument(
        "--disturbance-policy-speed",
        action="store_true",
        help="let the policy drive longitudinally in the disturbance episodes (no speed hold)",
    )
    p.add_argument("--disturbance-empty-road", action="store_true", help="no traffic in the disturbance episodes")
    p.add_argument(
        "--disturbance-highway-limits",
        action="store_true",
        help="keep the highway's lane speed limits in the speed-hold disturbance episodes (default: every lane's limits "
        "become the held speed +- 10 km/h, a road where it is legal, with traffic at those speeds)",
    )
    p.add_argument(
        "--disturbance-seeds",
        type=_positive_int,
        default=1,
        help="disturbance episodes per angle (seeds --seed, --seed + 1, ...)",
    )
    _settings_option(p, "--driver-kwargs", "the idm policies", '{"max_braking_imposed": 4.0}', DRIVER_SETTINGS)
    p.add_argument(
        "--critic-candidates",
        type=_positive_int,
        default=1,
        help="learned DSAC / E-DSAC policies pick the best of this many actor proposals by their critic (1 = the actor's)",
    )
    p.add_argument(
        "--critic-risk",
        type=float,
        default=0.0,
        help="score of a proposal: min_i (mu_i - RISK sigma_i) of the critic (critic standard deviations, >= 0)",
    )
    p.add_argument(
        "--critic-spread",
        type=float,
        default=1.0,
        help="the proposals' std as a multiple of the actor's (> 0)",
    )
    p.add_argument(
        "--critic-danger-below",
        type=float,
        default=None,
        help="keep the actor's action while its score is at least this (critic units); default: always choose",
    )
    p.add_argument(
        "--shield",
        action="store_true",
        help="drive each learned policy through the rule-based safety shield (edsac_envs.shield; not in the paper)",
    )
    _settings_option(p, "--shield-kwargs", "the safety shield (needs --shield)", '{"time_gap": 0.6}', SHIELD_SETTINGS)
    p.add_argument("--video", choices=["none", "gif", "mp4"], default="none", help="record one episode per policy")
    p.add_argument("--video-seconds", type=float, default=20.0, help="video length (s)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--out", default="results/eval", help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr (the result paths still print)")
    return p


def _parse_policy(arg: str) -> tuple[str | None, str]:
    if "=" in arg:
        name, spec = arg.split("=", 1)
        if not name:
            raise ValueError(f"--policy {arg!r}: empty name before '='")
        return name, spec
    return None, arg


def _env_config(text: str | None) -> dict[str, Any]:
    if not text:
        return {}
    if text.startswith("@"):
        text = Path(text[1:]).read_text()
    return json_object("--env-config", text)


def run_evaluation(
    policies: list[tuple[str | None, Any]],
    out: str | Path,
    config: Any,
    disturbance: Any = None,
    video: str = "none",
    video_seconds: float = 20.0,
    plots: bool = True,
    algo: str | None = None,
    notes: list[str] | None = None,
    progress: bool | Callable[[str], None] = True,
    progress_every_s: float | None = None,
    critic_selection: CriticSelection | None = None,
    shield: dict[str, float] | None = None,
) -> dict[str, Path]:
    """Evaluate every policy with the same protocol and write tables, figures and videos into ``out``.

    :param policies: ``(name or None, spec)`` pairs
    :param out: output folder
    :param config: :class:`~sb3_edsac.harness.evaluation.protocol.EvalConfig`
    :param disturbance: :class:`~sb3_edsac.harness.evaluation.protocol.DisturbanceConfig` or None
    :param video: ``"none"``, ``"gif"`` or ``"mp4"``
    :param video_seconds: video episode length (s)
    :param plots: write the figures
    :param algo: algorithm of zips
    :param notes: extra lines for ``summary.md``
    :param progress: per-policy progress lines (``True``: stderr, a callable: receives each line, ``False``: none;
        see :func:`~sb3_edsac.harness.evaluation.protocol.evaluate_progress_line`)
    :param progress_every_s: at most one progress line per this many seconds and policy (s; default
        :data:`~sb3_edsac.harness.evaluation.protocol.PROGRESS_EVERY_S`; 0 = every episode)
    :param critic_selection: learned DSAC / E-DSAC policies choose their actions among actor proposals by their
        critic (:func:`~sb3_edsac.harness.evaluation.policies.critic_guided`); ``None``: the actor's own actions
    :param shield: learned policies drive through the safety shield with these settings
        (:func:`~sb3_edsac.harness.evaluation.policies.shielded`; ``{}``: its defaults); ``None``: no shield
    :return: written files by name
    """
    guided = critic_selection if critic_selection is not None and critic_selection.active else None
    if guided is not None:
        policies = [(name or policy_label(spec), critic_guided(spec, guided, algo)) for name, spec in policies]
    if shield is not None:
        policies = [(name, shielded(spec, shield)) for name, spec in policies]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    names: set[str] = set()
    for name, spec in policies:
        res = evaluate_policy_protocol(
            spec,
            config,
            name=name,
            disturbance=disturbance,
            algo=algo,
            progress=progress,
            progress_every_s=PROGRESS_EVERY_S if progress_every_s is None else progress_every_s,
        )
        if res.name in names:
            raise ValueError(f"two policies are named {res.name!r}; name them with --policy NAME=SPEC")
        names.add(res.name)
        results.append(res)
    lane = "random" if config.start_lane is None else config.start_lane
    selection = [] if guided is None else [f"learned policies: {guided.describe()}"]
    if shield is not None:
        selection.append(
            f"learned policies through the safety shield (edsac_envs.shield), settings {json.dumps(shield, sort_keys=True)}"
        )
    notes = [
        *(notes or []),
        *selection,
        f"env {config.env_id}; {config.n_episodes} episodes of {config.duration_s:g} s per policy; start lane {lane}; "
        f"seeds {config.seed}..{config.seed + config.n_episodes - 1} (the same for every policy)",
    ]
    files = write_tables(results, out, notes=notes)
    if plots:
        files.update(plot_all(results, out))
    if video != "none":
        for (_name, spec), res in zip(policies, results):
            path, _ = record_video(
                spec,
                out / f"episode_{res.name}.{video}",
                config.env_id,
                config.seed,
                config.start_lane,
                video_seconds,
                config.env_config,
                name=res.name,
                algo=algo,
            )
            files[f"video_{res.name}"] = path
    return files


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``sb3-edsac evaluate`` (``sb3_edsac.harness.cli`` dispatches here).

    :param argv: arguments after ``evaluate``
    :return: exit status (0 ok, 2 bad arguments)
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        policies: list[tuple[str | None, Any]] = [_parse_policy(p) for p in args.policy]
        notes = []
        if args.driver_kwargs is not None:
            settings = parse_driver_kwargs(args.driver_kwargs)
            if not any(spec.lower() == "idm" for _, spec in policies):
                raise ValueError("--driver-kwargs: no --policy idm to give them to")
            policies = [(name, IDMDriverSpec(settings) if spec.lower() == "idm" else spec) for name, spec in policies]
            notes.append(f"IDM + MOBIL driver settings: {json.dumps(settings, sort_keys=True)}")
        lane = None if str(args.start_lane).lower() == "random" else int(args.start_lane)
        config = EvalConfig(
            env_id=args.env,
            n_episodes=args.episodes,
            duration_s=args.duration,
            start_lane=lane,
            seed=args.seed,
            env_config=_env_config(args.env_config),
            lane_change_window_s=args.lane_change_window,
        )
        selection = CriticSelection(args.critic_candidates, args.critic_risk, args.critic_spread, args.critic_danger_below)
        if args.shield_kwargs is not None and not args.shield:
            raise ValueError("--shield-kwargs: needs --shield")
        shield = numeric_settings("--shield-kwargs", args.shield_kwargs, SHIELD_SETTINGS) if args.shield_kwargs else {}
        if args.shield:
            SafetyShield.check_settings(shield)
    except ValueError as exc:
        parser.print_usage(sys.stderr)
        print(f"sb3-edsac evaluate: error: {exc}", file=sys.stderr)
        return 2
    dist = None
    if args.disturbance:
        dist = DisturbanceConfig(
            angles_deg=tuple(args.disturbance_angles),
            start_s=args.disturbance_start,
            duration_s=args.disturbance_duration,
            episode_s=args.disturbance_episode,
            start_lane=args.disturbance_lane,
            n_seeds=args.disturbance_seeds,
            hold_speed_kmh=None if args.disturbance_policy_speed else args.disturbance_speed,
            empty_road=args.disturbance_empty_road,
            test_road=not args.disturbance_highway_limits,
        )
    t0 = time.perf_counter()
    files = run_evaluation(
        policies,
        args.out,
        config,
        dist,
        args.video,
        args.video_seconds,
        not args.no_plots,
        args.algo,
        notes=notes,
        progress=not args.quiet,
        critic_selection=selection,
        shield=shield if args.shield else None,
    )
    print(f"evaluation done in {time.perf_counter() - t0:.1f} s; results in {Path(args.out).resolve()}")
    for key, path in files.items():
        print(f"  {key}: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
