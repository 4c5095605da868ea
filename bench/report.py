"""The report of the benchmark (``bench/run.py``): the goals (``GOALS``), each
one judged against the results (``evaluate``), and the results as the
markdown of ``bench/results/latest.md`` (``markdown``, with the tables of
bench/placement.py and bench/update_bench.py in their sections).
"""

from __future__ import annotations

import fairness
import latency
import placement
import scaling
import update_bench
import viewer_cost

GOALS = {
    # Issue 24's goals, each a ratio to a limit measured in the same run.
    "rust_unary_p50_over_floor": 2.0,
    "native_unary_p50_over_floor": 3.0,
    "grpcio_unary_p50_over_floor": 6.0,
    # The same-host path (no HTTP/2), held to the Rust and the native goal.
    "doorbell_rust_p50_over_floor": 2.0,
    "doorbell_python_p50_over_floor": 3.0,
    "vector_env_1024_fraction": 0.8,
    "batch_over_world_step": 1.0,
    "inprocess_steps_per_core": 3_000_000,
    "two_core_scaling_4096": 1.8,
    "server_code_allocs_per_step": 0,
    # Issue 38: a light client's p99 beside a heavy tenant, over its p99 alone.
    "light_p99_beside_heavy": fairness.GOAL_RATIO,
}


def fmt(x, unit=""):
    if x is None:
        return "-"
    if isinstance(x, (int, float)) and not isinstance(x, bool) and x >= 1000:
        return f"{x:,.0f}{unit}"
    if isinstance(x, float):
        return f"{x:.3g}{unit}"
    return f"{x}{unit}"


def _ratio(a, b):
    return a / b if (a and b) else None


def _goal(goal: str, value, met, detail: str) -> dict:
    return {"goal": goal, "value": value, "met": None if value is None else bool(met), "detail": detail}


def _latency_goals(res: dict) -> list:
    lat = res.get("latency", {})
    floor = lat.get("floor_p50_us")
    out = []
    pinned = res.get("placement", {}).get("same_core", {})
    for key, label, goal, placed in (
        ("rust_current", "Rust (loadgen, current-thread runtime)", "rust_unary_p50_over_floor", "rust"),
        ("python_native", "Python over the native transport", "native_unary_p50_over_floor", "python_native"),
        ("python_grpcio", "Python over grpcio", "grpcio_unary_p50_over_floor", "python"),
        ("rust_doorbell", "Rust through the step doorbell", "doorbell_rust_p50_over_floor", None),
        ("python_doorbell", "Python through the step doorbell", "doorbell_python_p50_over_floor", None),
    ):
        r = lat.get(key, {})
        ratio = r.get("ratio_to_floor")
        one_core = pinned.get(placed, {}).get("p50_us") if placed else None
        pinned_part = (
            ", and pinned to one core, where nothing overlaps and a call costs what both spend, its p50 is "
            f"{fmt(one_core)} us (placement)"
            if placed
            else "; same host only (no HTTP/2: a Unix-socket round trip and shared step results)"
        )
        detail = (
            f"p50 / p99 / p99.9 {fmt(r.get('p50_us'))} / {fmt(r.get('p99_us'))} / {fmt(r.get('p99_9_us'))} us "
            f"against a TCP ping-pong p50 of {fmt(floor)} us (default placement); CPU per call: server "
            f"{fmt(r.get('server_cpu_us_per_call'))} us, client {fmt(r.get('client_cpu_us_per_call'))} us "
            f"(together {fmt(r.get('cpu_ratio_to_floor'))}x the floor): a call takes at least the client's own "
            "CPU" + pinned_part
            if ratio is not None
            else lat.get("error", r.get("error", "not measured"))
        )
        if key == "rust_current" and lat.get("rust_multi", {}).get("ratio_to_floor"):
            detail += f"; multi-thread runtime: {fmt(lat['rust_multi']['ratio_to_floor'])}x"
        out.append(
            _goal(
                f"1-world unary Step p50 from {label} <= {GOALS[goal]:.0f}x the TCP ping-pong p50",
                ratio,
                ratio is not None and ratio <= GOALS[goal],
                detail,
            )
        )
    return out


def _fairness_goals(res: dict) -> list:
    fa = res.get("fairness")
    if not fa:
        return []
    out = []
    for phase, label in (("bomb", "the cost bomb"), ("greedy", "500 greedy StepStream sessions")):
        r = fa.get(f"beside_{phase}", {})
        ratio = r.get("p99_ratio")
        nice = fa.get("beside_greedy_nice19", {})
        detail = (
            f"p50 / p99 {fmt(r.get('p50_ms'))} / {fmt(r.get('p99_ms'))} ms beside, "
            f"{fmt(fa['alone'].get('p50_ms'))} / {fmt(fa['alone'].get('p99_ms'))} ms alone; light errors "
            f"{r.get('errors')}; heavy world-steps/s {fmt(r.get('heavy', {}).get('world_steps_per_s'))}"
            if ratio is not None
            else fa.get("error", r.get("error", "not measured"))
        )
        if phase == "greedy" and nice.get("p99_ratio") is not None:
            detail += f"; with the greedy client at nice 19 (the server's share): {fmt(nice['p99_ratio'])}x"
        out.append(
            _goal(
                f"light 1-world client's p99 beside {label} <= {GOALS['light_p99_beside_heavy']:.0f}x alone",
                ratio,
                bool(r.get("met")),
                detail,
            )
        )
    return out


def evaluate(res: dict) -> list:
    goals = _latency_goals(res) + _fairness_goals(res)
    crit = res.get("rust_inprocess", {}).get("criterion", {})

    def per_s(name):
        return crit.get(name, {}).get("per_s")

    ref = per_s("batch_step/fly_to_point_1thread/1024")
    py = res.get("python_remote", {})
    envs = {k.removeprefix("vector_env_1024_"): v for k, v in py.items() if k.startswith("vector_env_1024")}

    def fraction(v):
        # Paired windows when measured (both sides on one machine), else criterion's figure.
        return v.get("paired_ratio_median") or _ratio(v.get("world_steps_per_s"), ref)

    def shown(k, v):
        if "paired_ratio_median" not in v:
            return f"{k}: {fmt(v.get('world_steps_per_s'))} ({fmt(fraction(v))} of criterion's)"
        return (
            f"{k}: {fmt(v.get('world_steps_per_s'))} against {fmt(v.get('inprocess_1thread_median'))} in process, "
            f"{fmt(v['paired_ratio_median'])} (rounds {fmt(v.get('paired_ratio_min'))} to "
            f"{fmt(v.get('paired_ratio_max'))})"
        )

    best = max(envs, key=lambda k: fraction(envs[k]) or 0) if envs else None
    frac = fraction(envs[best]) if best else None
    goals.append(
        _goal(
            "Python gymnasium vector env, 1,024 worlds: >= 0.8 of in-process single-thread Batch::step",
            frac,
            frac is not None and frac >= GOALS["vector_env_1024_fraction"],
            "median per-round ratio of windows alternating with the in-process batch (world-steps/s): "
            + "; ".join(shown(k, v) for k, v in envs.items())
            + f"; criterion's in-process figure, minutes apart: {fmt(ref)}"
            + (f"; best: {best}" if best else ""),
        )
    )
    ws = per_s("world_step/fly_to_point")
    b1 = per_s("batch_step/fly_to_point_1thread/1024")
    bp = res.get("rust_inprocess", {}).get("batch_pairs", {})
    ratio = bp.get("ratio_median", _ratio(b1, ws))
    detail = (
        f"median of {bp.get('rounds')} paired windows (batch_pairs): batch {fmt(bp.get('batch_median'))} vs "
        f"World::step {fmt(bp.get('world_alone_median'))} world-steps/s (rounds {fmt(bp.get('ratio_min'))} "
        f"to {fmt(bp.get('ratio_max'))}; {fmt(bp.get('ratio_to_loop_median'))} of a World::step loop over the "
        f"same 1,024 worlds); criterion, minutes apart: batch {fmt(b1)} vs World::step {fmt(ws)}"
        if "ratio_median" in bp
        else f"batch {fmt(b1)} vs World::step {fmt(ws)} world-steps/s (criterion)"
    )
    goals.append(
        _goal(
            "Batch::step per world at least as fast as World::step (single thread, 1,024 worlds)",
            ratio,
            ratio is not None and ratio >= GOALS["batch_over_world_step"],
            detail + "; the batch also writes each world's observation and reward, which World::step does not",
        )
    )
    cpu = res.get("rust_inprocess", {}).get("step_loop_per_cpu_s", {}).get("fly_to_point")
    top = max(filter(None, [cpu, ws, b1, bp.get("batch_median")]), default=None)
    goals.append(
        _goal(
            "in-process world-steps/s per core >= 3,000,000 (dt_min and reward included)",
            top,
            top is not None and top >= GOALS["inprocess_steps_per_core"],
            f"best of step_loop per CPU-second {fmt(cpu)}, criterion World::step {fmt(ws)}, batch {fmt(b1)}, "
            f"batch in paired windows {fmt(bp.get('batch_median'))}",
        )
    )
    pairs = res.get("rust_inprocess", {}).get("scaling_pairs", {})
    p4 = pairs.get("fly_to_point/4096", {})
    sc = p4.get("ratio_median")
    seq = _ratio(per_s("batch_step/fly_to_point_rayon/4096"), per_s("batch_step/fly_to_point_1thread/4096"))
    others = ", ".join(
        f"{k} {fmt(v.get('ratio_median'))}" for k, v in pairs.items() if k not in ("fly_to_point/4096", "error")
    )
    goals.append(
        _goal(
            "Batch::step on both cores >= 1.8x one core at 4,096 worlds (near-linear)",
            sc,
            sc is not None and sc >= GOALS["two_core_scaling_4096"],
            f"median of {p4.get('rounds')} paired windows (scaling_pairs), fly_to_point: {fmt(sc)} "
            f"(rounds {fmt(p4.get('ratio_min'))} to {fmt(p4.get('ratio_max'))}; the pool stepped from a worker "
            f"{fmt(p4.get('pool_median'))}, one thread {fmt(p4.get('one_thread_median'))} world-steps/s); "
            f"called from outside the pool {fmt(p4.get('outside_ratio_median'))}; the machine's ceiling, two "
            f"threads apart with nothing shared, {fmt(p4.get('ceiling_median'))}, the pool at "
            f"{fmt(p4.get('pool_of_ceiling_median'))} of it; "
            f"{others}; criterion, one side after the other: {fmt(seq)}"
            if sc is not None
            else pairs.get("error", "not measured") + f"; criterion, one side after the other: {fmt(seq)}",
        )
    )
    al = res.get("allocations", {})
    ow = al.get("owners_1", {})
    mine = ow.get("by_owner_per_step", {}).get("uavsim_server", 0.0) if "allocs_per_step" in ow else None

    def owners(o):
        return ", ".join(f"{k} {v:.2g}" for k, v in o.get("by_owner_per_step", {}).items())

    goals.append(
        _goal(
            "no heap allocation per Step RPC in the server's own code (1 world)",
            mine,
            mine == 0,
            f"perf: {fmt(ow.get('allocs_per_step'))} allocations per call in the whole server, by owner: "
            f"{owners(ow)}; 1,024 worlds: {fmt(al.get('owners_1024', {}).get('allocs_per_step'))} "
            f"({owners(al.get('owners_1024', {}))}); uavsim_proto is tonic's generated service glue "
            "(its boxed futures), async_trait the future box its service trait's signature demands; "
            "heaptrack, whole process: "
            f"{fmt(al.get('server_unary1', {}).get('allocs_per_step'))} per call"
            if mine is not None
            else ow.get("error", al.get("error", "not measured")),
        )
    )
    return goals


def markdown(res: dict) -> str:
    L = []
    m = res["machine"]
    L.append(f"# uavsim bench ({res['started']})\n")
    L.append(
        f"{m['cpu']}, {m['cores']} cores, git {m['git']}; load average at start {res['loadavg_start']}, "
        f"end {res['loadavg_end']} (cores shared with other work: expect noise). Total {res['wall_s']:.0f} s.\n"
    )
    if res.get("merged"):
        L.append(
            "Sections rerun with `--merge` keep their own dates: "
            + ", ".join(f"{k} {v.get('started')} (load {v.get('loadavg_start')})" for k, v in res["sections"].items())
            + ".\n"
        )
    L.append("## World-steps per second\n")
    L.append(
        "| path | N worlds | world-steps/s | calls/s | p50 us | p99 us | server CPU us/world-step | client CPU us/call |"
    )
    L.append("|---|---:|---:|---:|---:|---:|---:|---:|")
    crit = res.get("rust_inprocess", {}).get("criterion", {})
    for k, v in crit.items():
        if k.startswith("dt_min"):
            continue
        n = v["elements"]
        L.append(
            f"| Rust in-process criterion {k} | {n} | {fmt(v['per_s'])} | {fmt(1e9 / v['ns_per_iter'])} | "
            f"{fmt(v['ns_per_iter'] / 1e3)} | - | - | - |"
        )
    for k, v in res.get("rust_inprocess", {}).get("step_loop", {}).items():
        L.append(f"| Rust in-process step_loop {k} | 1 | {fmt(v)} | {fmt(v)} | - | - | - | - |")
    for k, v in res.get("rust_inprocess", {}).get("step_loop_per_cpu_s", {}).items():
        L.append(
            f"| Rust in-process step_loop {k}, per CPU-second | 1 | {fmt(v)} | {fmt(v)} | - | - | {fmt(1e6 / v if v else None)} | - |"
        )
    for title, key in [("Python remote", "python_remote"), ("Rust remote (loadgen)", "rust_remote")]:
        for k, v in res.get(key, {}).items():
            if not isinstance(v, dict) or "world_steps_per_s" not in v:
                continue
            mode = k.replace("_", " ")
            L.append(
                f"| {title} {mode} | {v.get('num_worlds')} | {fmt(v.get('world_steps_per_s'))} | "
                f"{fmt(v.get('calls_per_s'))} | {fmt(v.get('p50_us'))} | {fmt(v.get('p99_us'))} | "
                f"{fmt(v.get('server_cpu_us_per_world_step'))} | {fmt(v.get('client_cpu_us_per_call'))} |"
            )
    for k, v in res.get("numpy", {}).items():
        n = v.get("num_envs", 1)
        L.append(
            f"| numpy gymnasium env {k.replace('_', ' ')} | {n} | {fmt(v['world_steps_per_s'])} | "
            f"{fmt(v['world_steps_per_s'] / n)} | - | - | - | - |"
        )
    co = res.get("python_remote", {}).get("client_overhead")
    if co:
        L.append("")
        il = co["interleaved"]
        L.append(
            f"Python 1-world unary step, interleaved p50: bare grpcio stub call {il['raw']['p50_us']:.0f} us, "
            f"with a deadline {il['raw_deadline']['p50_us']:.0f} us, uavsim agent.step {il['client']['p50_us']:.0f} us; "
            f"client library alone: encode+validate {co['client_encode_us']:.1f} us, decode {co['client_decode_us']:.1f} us."
        )
    dt = crit.get("dt_min/random_arena_states_2d")
    L.append("")
    if dt:
        L.append(
            f"dt_min alone (Rust, random arena states): {dt['ns_per_iter'] / 4096:.0f} ns per evaluation; "
            f"numpy-env port: {res.get('numpy', {}).get('single', {}).get('dt_min_us', float('nan')):.1f} us.\n"
        )
    L.append("## torchrl SAC (400-300, batch 256, 8 worlds, 1 torch thread)\n")
    L.append("| env | frames | updates | frames/s (whole loop) | collection frames/s | collect s | update s |")
    L.append("|---|---:|---:|---:|---:|---:|---:|")
    for k, v in res.get("sac", {}).items():
        if "error" in v:
            L.append(f"| {k} | error | | | | | |")
            continue
        L.append(
            f"| {k} | {v['frames']} | {v['updates']} | {fmt(v['frames_per_s'])} | {fmt(v['collect_frames_per_s'])} | "
            f"{v['collect_s']:.1f} | {v['update_s']:.1f} |"
        )
    rd = res.get("render")
    if rd:
        L.append("\n## Rendering (`bench/render_bench.py`, 640x480, goal 200 frames/s)\n")
        L.append(
            rd["error"]
            if "error" in rd
            else f"{rd['frames_per_s']} frames/s with a {rd['trail']}-step trail "
            f"(Bezier curve drawn: {rd['bezier_drawn']}; load {rd['loadavg']})"
        )
    vw = res.get("viewer")
    if vw:
        L.append("\n## The web viewer's cost to stepping (`bench/viewer_cost.py`, Rust loadgen)\n")
        L.append(vw["error"] if "error" in vw else viewer_cost.table(vw))
    sc = res.get("scaling")
    if sc:
        L.append("\n## Concurrent 1-world sessions (`bench/scaling.py`, unary, 4 loadgen processes)\n")
        L.append(sc["error"] if "error" in sc else scaling.table(sc))
    fa = res.get("fairness")
    if fa:
        L.append("\n## A light client beside heavy tenants (`bench/fairness.py`)\n")
        L.append(fa["error"] if "error" in fa else fairness.markdown(fa))
    up = res.get("updates")
    if up:
        L.append("\n## Gradient updates (`bench/update_bench.py`, ms per update, medians)\n")
        L.append(up["error"] if "error" in up else update_bench.markdown(up))
    w1 = res.get("worker_threads_1", {})
    if w1:
        L.append("\n## One async worker (`--worker-threads 1`), 1-world unary Step\n")
        for k, label in (("python_unary_1", "Python"), ("rust_unary_1", "Rust loadgen")):
            v = w1.get(k, {})
            L.append(
                f"- {label}: p50 {fmt(v.get('p50_us'))} us, p99 {fmt(v.get('p99_us'))} us, "
                f"{fmt(v.get('calls_per_s'))} calls/s"
            )
    lt = res.get("latency")
    if lt:
        L.append("\n## Single-call latency against its floor (`bench/latency.py`, default placement)\n")
        L.append(lt["error"] if "error" in lt else latency.markdown(lt))
    pl = res.get("placement")
    if pl:
        L.append("\n## Placement: client and server on one core or on two (`bench/placement.py`)\n")
        L.append(placement.markdown(pl))
    L.append("\n## Heap allocations per step (heaptrack)\n")
    al = res.get("allocations", {})
    if "error" in al:
        L.append(al["error"])
    else:
        L.append(f"- in-process World::step: {fmt(al.get('world_step_in_process', {}).get('allocs_per_step'))}")
        for k in ("owners_1", "owners_1024"):
            v = al.get(k, {})
            if "allocs_per_step" in v:
                by = ", ".join(f"{o} {c:.2g}" for o, c in v["by_owner_per_step"].items())
                L.append(
                    f"- release server, Step RPC of {v['num_worlds']} worlds, perf: {v['allocs_per_step']:.3g} "
                    f"allocation calls per call, by owner: {by}"
                )
        for k in ("server_unary1", "server_unary1024"):
            v = al.get(k, {})
            L.append(
                f"- release server, Step RPC of {v.get('num_worlds')} worlds, heaptrack: "
                f"{fmt(v.get('allocs_per_step'))} allocations per call"
            )
    L.append("\n## Goals\n")
    L.append("| goal | value | met | detail |")
    L.append("|---|---:|---|---|")
    for g in res["goals"]:
        met = {True: "met", False: "NOT met", None: "not measured"}[g["met"]]
        L.append(f"| {g['goal']} | {fmt(g['value'])} | {met} | {g['detail']} |")
    return "\n".join(L) + "\n"
