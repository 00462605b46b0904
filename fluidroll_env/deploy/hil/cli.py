"""``python -m fluidroll_env.hil --policy DIR``: hardware in the loop, simulated (see `harness`).

    python -m fluidroll_env.hil --policy exports/ppo-proto                    # the C export, compiled here
    python -m fluidroll_env.hil --policy exports/ppo-proto --feed-latency      # measured latency into action_delay
    python -m fluidroll_env.hil --policy exports/ppo-proto --device /dev/ttyACM0 --baud 115200   # a real board
    python -m fluidroll_env.hil --policy exports/ppo-proto --command ./my_policy_process

The env (id and settings) is the one in ``DIR/manifest.json`` unless ``--env`` names another.
Prints the latency distribution; exit status 0 for a clean run, 1 for a run that failed on a
fault (the fault is printed, the log kept in ``--out``), 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import tempfile

__all__ = ["main", "parse_args", "fed_back_env_kwargs"]


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m fluidroll_env.hil", description=__doc__.splitlines()[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--policy", required=True, help="an export folder of python -m fluidroll_env.export (with C)")
    link = p.add_mutually_exclusive_group()
    link.add_argument("--command", default=None,
                      help="the policy process to run instead of the compiled C export (speaks the line protocol)")
    link.add_argument("--device", default=None, help="a serial device or pty with the policy at its other end")
    p.add_argument("--baud", type=int, default=115200, help="baud rate of --device")
    p.add_argument("--env", default=None, help="env id (default: the manifest's)")
    p.add_argument("--env-kwargs", nargs="*", default=None, metavar="K:V",
                   help="env keyword arguments (default: the manifest's)")
    p.add_argument("--episodes", type=int, default=1, help="episodes to run")
    p.add_argument("--seed", type=int, default=0, help="episode j starts from env.reset(seed=seed + j)")
    p.add_argument("--deadline", type=float, default=None,
                   help="seconds an answer may take before the policy counts as stalled (default 5 control periods)")
    p.add_argument("--feed-latency", action="store_true",
                   help="measure the round trip first and add its median to the env's action_delay")
    p.add_argument("--calibration-steps", type=int, default=50, help="exchanges measured for --feed-latency")
    p.add_argument("--no-realtime", action="store_true", help="do not wait for the control period between steps")
    p.add_argument("--out", default="hil", help="folder of hil_log.csv and hil.json")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p.parse_args(argv)


def fed_back_env_kwargs(env_id: str, env_kwargs: dict, latency: float) -> dict:
    """``env_kwargs`` with ``latency`` (s) added to the env's action_delay, and to its randomised range if any."""
    import gymnasium as gym

    from ...physics.settings import EnvSettings

    base = {**gym.spec(env_id).kwargs, **env_kwargs}
    out = dict(env_kwargs)
    out["action_delay"] = float(base.get("action_delay", EnvSettings().action_delay)) + latency
    randomize = base.get("randomize")
    if isinstance(randomize, dict) and "action_delay" in randomize:
        span = randomize["action_delay"]
        if not (isinstance(span, (tuple, list)) and len(span) == 2):
            raise ValueError(f"{env_id} randomises action_delay as {span!r}; --feed-latency shifts a (low, high) "
                             "range only")
        out["randomize"] = {**randomize, "action_delay": (float(span[0]) + latency, float(span[1]) + latency)}
    return out


def _calibrate(link, env, steps: int, deadline: float, start_timeout: float) -> float:
    """The median round trip (s) of ``steps`` exchanges of the reset observation, at the control period."""
    import time

    import numpy as np

    from .harness import parse_answer
    from .links import LinkFault

    obs, _ = env.reset(seed=0)
    link.send("reset")
    if link.receive(start_timeout) != "ok":
        raise LinkFault("garbage", "the policy did not answer 'ok' to reset")
    line = " ".join(f"{float(v):.9g}" for v in np.asarray(obs, np.float32))
    times = []
    for k in range(steps):
        t0 = time.perf_counter()
        link.send(f"{k} {line}")
        parse_answer(link.receive(deadline), k)
        times.append(time.perf_counter() - t0)
        time.sleep(max(0.0, env.unwrapped.dt - (time.perf_counter() - t0)))
    return float(np.median(times))


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        import gymnasium as gym  # the ids are registered: importing this module imported fluidroll_env

        from ...control.exported import compile_c, read_manifest
        from ...studies.evaluation import parse_env_kwargs
        from .harness import latency_histogram, latency_summary, run_hil
        from .links import LinkFault, ProcessLink, SerialLink

        if args.episodes < 1 or args.calibration_steps < 1:
            raise ValueError("--episodes and --calibration-steps must be ≥ 1")
        if args.deadline is not None and not args.deadline > 0:
            raise ValueError(f"--deadline must be > 0 s, got {args.deadline}")
        manifest = read_manifest(args.policy)
        if manifest is None:
            raise ValueError(f"{args.policy} holds no manifest.json (python -m fluidroll_env.export writes it)")
        env_id = args.env or manifest["env_id"]
        env_kwargs = parse_env_kwargs(args.env_kwargs) if args.env_kwargs is not None else manifest["env_kwargs"]
        build = tempfile.TemporaryDirectory(prefix="fluidroll-hil-")
        if args.device:
            make_link = lambda: SerialLink(args.device, args.baud)  # noqa: E731
        elif args.command:
            make_link = lambda: ProcessLink(shlex.split(args.command))  # noqa: E731
        else:
            sources = [os.path.join(args.policy, name) for name in ("fluidroll_policy.c", "fluidroll_policy_main.c")]
            if not all(os.path.isfile(s) for s in sources):
                raise ValueError(f"{args.policy} holds no C export (export it with --format c)")
            exe = compile_c(sources, os.path.join(build.name, "policy"))
            make_link = lambda: ProcessLink([exe])  # noqa: E731
        env = gym.make(env_id, **env_kwargs)
        deadline = args.deadline if args.deadline is not None else 5.0 * env.unwrapped.dt
        meta = {"policy": args.policy, "env_id": env_id, "env_kwargs": env_kwargs,
                "source_sha256": manifest.get("source", {}).get("sha256")}
        link = make_link()
        if args.feed_latency:
            try:
                latency = _calibrate(link, env, args.calibration_steps, deadline, 10.0)
            except LinkFault as fault:
                link.close()
                print(f"python -m fluidroll_env.hil: calibration failed: {fault}", file=sys.stderr)
                return 1
            env_kwargs = fed_back_env_kwargs(env_id, env_kwargs, latency)
            env = gym.make(env_id, **env_kwargs)
            meta.update(env_kwargs=env_kwargs, fed_latency_s=latency)
            print(f"measured median round trip {latency * 1e3:.3f} ms, added to action_delay "
                  f"(now {env_kwargs['action_delay'] * 1e3:.3f} ms)", file=sys.stderr)
        result = run_hil(env, link, episodes=args.episodes, seed=args.seed, deadline=deadline,
                         realtime=not args.no_realtime, out=args.out, meta=meta, progress=not args.no_progress)
        build.cleanup()
    except (ValueError, LookupError) as exc:
        print(f"python -m fluidroll_env.hil: error: {exc}", file=sys.stderr)
        return 2
    except LinkFault as fault:
        print(f"python -m fluidroll_env.hil: error: {fault}", file=sys.stderr)
        return 1
    s = latency_summary(result.latencies)
    print(f"{env_id}, {result.steps} steps in {result.wall_seconds:.2f} s over {link.description}")
    if s["count"]:
        print(f"round-trip latency (ms): mean {s['mean_ms']:.3f}, min {s['min_ms']:.3f}, p50 {s['p50_ms']:.3f}, "
              f"p90 {s['p90_ms']:.3f}, p99 {s['p99_ms']:.3f}, max {s['max_ms']:.3f}; "
              f"{result.overruns} answers later than the {env.unwrapped.dt * 1e3:g} ms period")
        print(latency_histogram(result.latencies), end="")
    for e in result.episodes:
        print(f"episode seed {e['seed']}: {e['steps']} steps in {e.get('wall_seconds', 0.0):.3f} s, distance "
              f"{e['distance']:.4f} m, return {e['return']:.4f}{'' if e['completed'] else ' (not completed)'}")
    print(f"log: {os.path.join(args.out, 'hil_log.csv')}, summary: {os.path.join(args.out, 'hil.json')}")
    if result.failed:
        print(f"python -m fluidroll_env.hil: FAILED: {result.fault}; the motor command was set to 0", file=sys.stderr)
        return 1
    return 0
