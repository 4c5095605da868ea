"""The report of the benchmark (``bench/run.py``): the goals (``GOALS``), each
one judged against the results (``evaluate``), and the results as the
markdown of ``bench/results/latest.md`` (``markdown``, with the tables of
bench/placement.py and bench/update_bench.py in their sections).
"""

from __future__ import annotations

import placement
import scaling
import update_bench
import viewer_cost

GOALS = {
    "inprocess_steps_per_core": 2_000_000,
    "python_batched_1024_fraction": 0.5,
    "python_unary_p50_us": 150.0,
    "rust_unary_p50_us": 60.0,
    "server_allocs_per_step": 0,
}


def fmt(x, unit=""):
    if x is None:
        return "-"
    if isinstance(x, float) and x >= 1000:
        return f"{x:,.0f}{unit}"
    if isinstance(x, float):
        return f"{x:.3g}{unit}"
    return f"{x}{unit}"


def evaluate(res: dict) -> list:
    goals = []
    crit = res.get("rust_inprocess", {}).get("criterion", {})
    single = {
        int(k.rsplit("/", 1)[1]): v["per_s"]
        for k, v in crit.items()
        if k.startswith("batch_step/fly_to_point_1thread/")
    }
    ws = crit.get("world_step/fly_to_point", {}).get("per_s")
    ref = single.get(1024) or ws or res.get("rust_inprocess", {}).get("step_loop", {}).get("fly_to_point")
    best = max([*single.values(), ws or 0]) if (single or ws) else ref
    cpu = res.get("rust_inprocess", {}).get("step_loop_per_cpu_s", {}).get("fly_to_point")
    val = cpu or best
    goals.append(
        {
            "goal": "in-process world-steps/s per core >= 2,000,000",
            "value": val,
            "detail": (
                f"step_loop fly_to_point steps per CPU-second of the process (load-independent); "
                f"best wall-clock criterion single-thread figure {fmt(best)}"
            ),
            "met": bool(val and val >= GOALS["inprocess_steps_per_core"]),
        }
    )
    py = res.get("python_remote", {})
    b = py.get("unary_1024", {}).get("world_steps_per_s")
    bs = py.get("stream_1024_d2", {}).get("world_steps_per_s")
    bn = py.get("native_unary_1024", {}).get("world_steps_per_s")
    bns = py.get("native_stream_1024_d2", {}).get("world_steps_per_s")
    frac = b / ref if (b and ref) else None
    frac_s = bs / ref if (bs and ref) else None
    goals.append(
        {
            "goal": "Python batched N=1024 >= 50% of in-process single-core rate",
            "value": frac,
            "detail": (
                f"unary Step: {fmt(b)} / {fmt(ref)} world-steps/s (in-process: batch_step 1thread N=1024); "
                f"StepStream with two 1024-world requests in flight: {fmt(bs)}, i.e. {fmt(frac_s)} "
                f"({'meets' if frac_s and frac_s >= GOALS['python_batched_1024_fraction'] else 'misses'} it); "
                f"over the native transport: unary {fmt(bn)}, i.e. {fmt(bn / ref if (bn and ref) else None)}, "
                f"StepStream depth 2 {fmt(bns)}, i.e. {fmt(bns / ref if (bns and ref) else None)}"
            ),
            "met": bool(frac and frac >= GOALS["python_batched_1024_fraction"]),
        }
    )
    p50 = py.get("unary_1", {}).get("p50_us")
    np50 = py.get("native_unary_1", {}).get("p50_us")
    goals.append(
        {
            "goal": "Python unary step p50 <= 150 us",
            "value": p50,
            "detail": f"1 world, unary Step over grpcio; over the native transport: {fmt(np50)} us",
            "met": bool(p50 and p50 <= GOALS["python_unary_p50_us"]),
        }
    )
    rp50 = res.get("rust_remote", {}).get("unary_1", {}).get("p50_us")
    goals.append(
        {
            "goal": "Rust unary step p50 <= 60 us",
            "value": rp50,
            "detail": "loadgen, 1 session x 1 world, unary",
            "met": bool(rp50 is not None and rp50 <= GOALS["rust_unary_p50_us"]),
        }
    )
    pl = res.get("placement", {})
    floor = pl.get("two_cores", {}).get("tcp_pingpong", {}).get("p50_us")
    for lang, key, col in (
        ("Python", "python_unary_p50_us", "python"),
        ("Python (native transport)", "python_unary_p50_us", "python_native"),
        ("Rust", "rust_unary_p50_us", "rust"),
    ):
        one = pl.get("same_core", {}).get(col, {}).get("p50_us")
        two = pl.get("two_cores", {}).get(col, {}).get("p50_us")
        goals.append(
            {
                "goal": f"{lang} unary step p50 <= {GOALS[key]:.0f} us, client and server pinned to one core",
                "value": one,
                "detail": (
                    f"server --worker-threads 1; pinned to two cores instead: {fmt(two)} us; a bare "
                    f"150-byte TCP ping-pong between two cores already takes {fmt(floor)} us p50, on one "
                    f"core {fmt(pl.get('same_core', {}).get('tcp_pingpong', {}).get('p50_us'))} us"
                    if one is not None
                    else pl.get("error", "not measured")
                ),
                "met": bool(one is not None and one <= GOALS[key]) if one is not None else None,
            }
        )
    al = res.get("allocations", {})
    srv = al.get("server_unary1", {}).get("allocs_per_step")
    sim = al.get("server_unary1", {}).get("allocs_per_step_in_sim")
    goals.append(
        {
            "goal": "no heap allocation per step on the server's hot path",
            "value": srv,
            "detail": (
                f"server allocs/Step RPC (1 world): {fmt(srv)} in all, {fmt(sim)} inside sim code, "
                f"{fmt(al.get('server_unary1', {}).get('allocs_per_step_in_server_code'))} in server/src code "
                f"(the future box of tonic's async_trait service method), the rest in tonic/hyper/h2; "
                f"in-process World::step: {fmt(al.get('world_step_in_process', {}).get('allocs_per_step'))}"
                if srv is not None
                else al.get("error", "not measured")
            ),
            "met": (srv == 0) if srv is not None else None,
        }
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
        for k in ("server_unary1", "server_unary1024"):
            v = al.get(k, {})
            L.append(
                f"- release server, Step RPC of {v.get('num_worlds')} worlds: {fmt(v.get('allocs_per_step'))} "
                f"allocations per call ({fmt(v.get('allocs_per_step_in_sim'))} with sim code on the stack, "
                f"{fmt(v.get('allocs_per_step_in_server_code'))} in server/src code (edge, reply, session, registry, service, stream), the rest in tonic/hyper/h2)"
            )
    L.append("\n## Goals\n")
    L.append("| goal | value | met | detail |")
    L.append("|---|---:|---|---|")
    for g in res["goals"]:
        met = {True: "met", False: "NOT met", None: "not measured"}[g["met"]]
        L.append(f"| {g['goal']} | {fmt(g['value'])} | {met} | {g['detail']} |")
    return "\n".join(L) + "\n"
