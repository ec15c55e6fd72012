"""MiniSom and somoclu on the arrays that `som_peers export` wrote, side by side with
motionmap's trainings from `som_peers train`.

    python peers.py table OUT_DIR      trains every peer (one child process per trainer and
                                       thread count), then scores every codebook and prints
                                       the markdown table
    python peers.py one PEER WORKLOAD OUT_DIR REPEATS
                                       one peer on one workload (the child; prints JSON)
    python peers.py bmu OUT_DIR REPEATS
                                       numpy/OpenBLAS best-matching units of the frames
                                       `som_peers bmu` mapped (the child; prints JSON)

Every trainer starts from the same map (`init_<workload>.npy`: motionmap's PCA start) and
every trained codebook, motionmap's included, is scored by `errors()` below, so the QE and
TE columns come from one piece of code.
"""

import json
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np


# --- the paper's schedules (motionmap_engine::som::alpha / sigma), t = epoch, n = epochs ---

def paper_alpha(alpha0, t, n):
    """alpha(t) = max(0.01, 0.8 (1 - t/n)); MiniSom passes alpha0 = 0.8."""
    return max(0.01, alpha0 * (1.0 - t / n))


def paper_sigma(sigma0, t, n):
    """sigma(t) = max(0.5, 0.25 (nx + ny) (1 - t/n)); MiniSom passes sigma0."""
    return max(0.5, sigma0 * (1.0 - t / n))


# --- scoring ---

def errors(data, codebook, chunk=4096):
    """QE (mean Euclidean distance of each vector to its best node) and TE (share of
    vectors whose best and second-best nodes are not 8-neighbours on the grid) of a
    codebook shaped (ny, nx, dim); node (y, x) is grid cell (x, y). float64 throughout."""
    ny, nx, dim = codebook.shape
    w = codebook.reshape(ny * nx, dim).astype(np.float64)
    ww = np.einsum("ij,ij->i", w, w)
    qe_sum = 0.0
    bad = 0
    for lo in range(0, len(data), chunk):
        x = np.asarray(data[lo:lo + chunk], dtype=np.float64)
        # ||x - w||^2 up to the per-row constant ||x||^2, which does not change the ranking.
        d = ww[None, :] - 2.0 * (x @ w.T)
        two = np.argpartition(d, 1, axis=1)[:, :2]
        rows = np.arange(len(x))
        first_is_best = d[rows, two[:, 0]] <= d[rows, two[:, 1]]
        best = np.where(first_is_best, two[:, 0], two[:, 1])
        second = np.where(first_is_best, two[:, 1], two[:, 0])
        # The distance itself directly, not from the expansion (no cancellation).
        qe_sum += np.sqrt(((x - w[best]) ** 2).sum(axis=1)).sum()
        bx, by = best % nx, best // nx
        sx, sy = second % nx, second // nx
        bad += int((np.maximum(np.abs(bx - sx), np.abs(by - sy)) > 1).sum())
    return qe_sum / len(data), bad / len(data)


# --- the peers (one per child process) ---

def train_minisom(data, init, wl, stock_sigma):
    """MiniSom's online SOM: one update per sample, the paper's learning rate as a callable
    (MiniSom accepts one), and the paper's sigma by replacing MiniSom's sigma decay function
    (MiniSom's constructor only takes named ones; the update rule itself is MiniSom's
    unchanged). `stock_sigma` keeps MiniSom's closest named choice, 'linear_decay_to_one'
    (sigma0 linearly towards 1 instead of the paper's floor 0.5)."""
    from minisom import MiniSom

    ny, nx, dim = init.shape
    som = MiniSom(ny, nx, dim, sigma=wl["sigma0"], learning_rate=wl["alpha0"],
                  decay_function=paper_alpha, neighborhood_function="gaussian",
                  topology="rectangular", activation_distance="euclidean",
                  random_seed=0,
                  sigma_decay_function="linear_decay_to_one")
    if not stock_sigma:
        som._sigma_decay_function = paper_sigma
    som._weights = init.astype(np.float64)  # the shared start, (ny, nx, dim) like ours
    # use_epochs: t passed to the schedules is the epoch, as in the paper; random_order
    # shuffles the samples once (MiniSom reuses that order every epoch).
    som.train(data, wl["epochs"], random_order=True, use_epochs=True)
    return som.get_weights()


def train_somoclu(data, init, wl):
    """somoclu's batch SOM (dense CPU kernel, OpenMP threads from OMP_NUM_THREADS), Gaussian
    exp(-d^2 / 2 (std_coeff radius)^2) with std_coeff = 1 so radius = sigma, no cut-off
    (compactsupport=False), radius cooled linearly from the paper's sigma(0) to the paper's
    sigma at the last epoch. Its learning rate (scale) cancels in a batch update."""
    import somoclu

    ny, nx, dim = init.shape
    n = wl["epochs"]
    sigma_last = paper_sigma(wl["sigma0"], n - 1, n)
    som = somoclu.Somoclu(nx, ny, initialcodebook=init.reshape(ny * nx, dim).copy(),
                          kerneltype=0, maptype="planar", gridtype="rectangular",
                          compactsupport=False, neighborhood="gaussian", std_coeff=1.0,
                          verbose=0)
    som.train(data, epochs=n, radius0=wl["sigma0"], radiusN=sigma_last,
              radiuscooling="linear", scale0=wl["alpha0"], scaleN=wl["alpha_min"],
              scalecooling="linear")
    return np.asarray(som.codebook).reshape(ny, nx, dim)


def one(peer, workload, out_dir, repeats):
    meta = json.load(open(os.path.join(out_dir, "meta.json")))
    wl = next(w for w in meta["workloads"] if w["name"] == workload)
    samples32 = np.load(os.path.join(out_dir, wl["data"]))
    init = np.load(os.path.join(out_dir, wl["init"]))
    times, cpu = [], []
    for _ in range(repeats):
        if peer.startswith("minisom"):
            data = samples32.astype(np.float64)  # MiniSom's own dtype (its weights are f64)
            t, c = time.perf_counter(), time.process_time()
            cb = train_minisom(data, init, wl, stock_sigma=(peer == "minisom-stock"))
        elif peer == "somoclu":
            data = np.ascontiguousarray(samples32, dtype=np.float32)
            t, c = time.perf_counter(), time.process_time()
            cb = train_somoclu(data, init, wl)
        else:
            raise SystemExit(f"unknown peer {peer}")
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    threads = int(os.environ.get("OMP_NUM_THREADS", "1")) if peer == "somoclu" else 1
    name = f"{peer}_{threads}t_{workload}.npy"
    np.save(os.path.join(out_dir, name), cb.astype(np.float32))
    print(json.dumps({"workload": workload, "peer": peer, "threads": threads,
                      "wall_s": statistics.median(times), "runs_s": times,
                      "cpu_s": statistics.median(cpu),
                      "finite": bool(np.isfinite(cb).all()), "codebook": name}))


def bmu_numpy(out_dir, repeats):
    """The best node of every frame of bmu_frames.npy on bmu_map.npy the way numpy users
    write it: float32, ||w||^2 - 2 x.w^T through OpenBLAS's sgemm, argmin, in chunks of
    16,384 frames (the full distance matrix would not fit in cache or memory)."""
    x = np.load(os.path.join(out_dir, "bmu_frames.npy"))
    cb = np.load(os.path.join(out_dir, "bmu_map.npy"))
    w = cb.reshape(-1, cb.shape[-1]).astype(np.float32)
    ww = np.einsum("ij,ij->i", w, w)
    times, cpu, nodes = [], [], None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = np.empty(len(x), dtype=np.int64)
        for lo in range(0, len(x), 16384):
            out[lo:lo + 16384] = np.argmin(ww[None, :] - 2.0 * (x[lo:lo + 16384] @ w.T), axis=1)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
        nodes = out
    mine = np.load(os.path.join(out_dir, "bmu_motionmap.npy")).astype(np.int64)
    # Where they differ, are the two nodes equally near (a tie or a rounding-level gap)?
    diff = np.nonzero(mine != nodes)[0]
    gap = 0.0
    if len(diff):
        d_m = ((x[diff] - w[mine[diff]]) ** 2).sum(axis=1)
        d_n = ((x[diff] - w[nodes[diff]]) ** 2).sum(axis=1)
        gap = float(np.max(np.abs(d_m - d_n) / np.maximum(d_n, 1e-12)))
    print(json.dumps({"frames": int(len(x)), "wall_s": statistics.median(times),
                      "runs_s": times, "cpu_s": statistics.median(cpu),
                      "threads": int(os.environ.get("OPENBLAS_NUM_THREADS", "0")),
                      "agree": float(1.0 - len(diff) / len(x)), "worst_rel_gap": gap}))


def som_peers(args, repeats):
    """stdout of motionmap's `som_peers` with `repeats` runs per timing (its path in
    PEERS_SOM_PEERS, which run.sh sets), or None without it."""
    exe = os.environ.get("PEERS_SOM_PEERS")
    if not exe:
        return None
    env = dict(os.environ, PEERS_REPEATS=str(repeats))
    return subprocess.run([exe] + args, env=env, check=True, capture_output=True,
                          text=True).stdout


def mm_online_now(out_dir):
    """motionmap's two-thread online training of the paper workload, one run, now (s)."""
    out = som_peers(["online", out_dir, "2"], 1)
    for line in (out or "").splitlines():
        if line.startswith("online 2 threads:"):
            return float(line.split()[3])
    return None


def numpy_bmu_run(out_dir, threads, repeats):
    """One `bmu` child: numpy's BMU on `threads` threads, its JSON."""
    env = dict(os.environ)
    env["OPENBLAS_NUM_THREADS"] = str(threads)
    env["OMP_NUM_THREADS"] = str(threads)
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "bmu", out_dir,
                          str(repeats)], env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def bmu_table(out_dir):
    """The BMU comparison's lines: motionmap's kernel against numpy on 1 and 2 threads, then
    back-to-back pairs (the VM's speed moves within minutes: a pair sees one speed)."""
    mm = json.load(open(os.path.join(out_dir, "bmu.json")))
    lines = [f"**BMU**: {mm['frames']:,} frames × {mm['dim']} on the trained "
             f"{mm['nodes']}-node paper map (`{mm['codebook']}`)", "",
             "| mapper | threads | wall (s) | frames/s | ÷ motionmap | nodes equal to motionmap's |",
             "|---|---|---|---|---|---|",
             f"| motionmap BmuSearcher | {mm['threads']} | {mm['wall_s']:.3f} "
             f"| {mm['frames'] / mm['wall_s'] / 1e6:.2f} M | 1.00× | – |"]
    for threads in (2, 1):
        print(f"# numpy BMU, {threads} thread(s) ...", file=sys.stderr, flush=True)
        r = numpy_bmu_run(out_dir, threads, os.environ.get("PEERS_REPEATS", "3"))
        lines.append(f"| numpy {np.__version__} + OpenBLAS, float32 | {threads} "
                     f"| {r['wall_s']:.3f} | {r['frames'] / r['wall_s'] / 1e6:.2f} M "
                     f"| {r['wall_s'] / mm['wall_s']:.2f}× | {r['agree']:.5f} "
                     f"(worst relative gap {r['worst_rel_gap']:.1e}) |")
    pairs = []
    for _ in range(int(os.environ.get("PEERS_BMU_PAIRS", "5"))):
        out = som_peers(["bmu-time", out_dir], 3)
        if out is None:
            break
        ours = json.loads(out.strip().splitlines()[-1])["wall_s"]
        pairs.append((ours, numpy_bmu_run(out_dir, 2, 3)["wall_s"]))
    if pairs:
        ratios = sorted(n / m for m, n in pairs)
        lines.append("")
        lines.append(f"Back to back, {len(pairs)} pairs (`som_peers bmu-time`, then numpy on 2 "
                     f"threads, each the median of 3 runs): numpy ÷ motionmap median {statistics.median(ratios):.2f}× "
                     f"(range {ratios[0]:.2f}–{ratios[-1]:.2f}×; pairs "
                     + ", ".join(f"{m:.3f}/{n:.3f} s" for m, n in pairs) + ").")
    return lines


# --- the driver ---

LABELS = {
    "minisom": "MiniSom {v} (online, paper schedule)",
    "minisom-stock": "MiniSom {v} (online, stock σ decay: linear to 1)",
    "somoclu": "somoclu {v} (batch)",
}


def cpu_model():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine()


def blas_info():
    try:
        from threadpoolctl import threadpool_info
        return "; ".join(f"{i.get('internal_api')} {i.get('version')} "
                         f"{i.get('architecture', '?')} kernel, {i.get('num_threads')} threads"
                         for i in threadpool_info() if i.get("user_api") == "blas")
    except ImportError:
        return "threadpoolctl not installed"


def table(out_dir):
    load_before = os.getloadavg()[0]
    reps = int(os.environ.get("PEERS_REPEATS", "3"))
    mini_reps = int(os.environ.get("PEERS_MINISOM_REPEATS", "1"))
    with_stock = os.environ.get("PEERS_MINISOM_STOCK", "1") != "0"
    meta = json.load(open(os.path.join(out_dir, "meta.json")))
    mm = [json.loads(l) for l in open(os.path.join(out_dir, "motionmap.jsonl")) if l.strip()]

    from importlib.metadata import version
    versions = {"minisom": version("minisom"), "minisom-stock": version("minisom"),
                "somoclu": version("somoclu")}

    jobs = []  # (workload, peer, threads, repeats)
    for wl in meta["workloads"]:
        jobs.append((wl["name"], "minisom", 1, mini_reps))
        if with_stock and wl["name"] == "paper":
            jobs.append((wl["name"], "minisom-stock", 1, mini_reps))
        jobs.append((wl["name"], "somoclu", 2, reps))
        jobs.append((wl["name"], "somoclu", 1, reps))

    peers = []
    for workload, peer, threads, r in jobs:
        env = dict(os.environ)
        env["OMP_NUM_THREADS"] = str(threads)
        if peer.startswith("minisom"):
            # PEERS.md: without these MiniSom's timings swing ~3x with the heap's state.
            env["MALLOC_MMAP_THRESHOLD_"] = "4000000"
            env["MALLOC_TRIM_THRESHOLD_"] = "100000000"
        print(f"# {peer} on {workload}, {threads} thread(s), {r} run(s) ...",
              file=sys.stderr, flush=True)
        # MiniSom on the paper workload is bracketed by runs of motionmap's online trainer,
        # so that the ratio also comes from one moment of a machine whose speed moves.
        bracket = peer == "minisom" and workload == "paper"
        before = mm_online_now(out_dir) if bracket else None
        out = subprocess.run([sys.executable, os.path.abspath(__file__), "one", peer,
                              workload, out_dir, str(r)],
                             env=env, check=True, capture_output=True, text=True)
        res = json.loads(out.stdout.strip().splitlines()[-1])
        after = mm_online_now(out_dir) if bracket else None
        if before and after:
            res["bracket"] = (before, after)
        print(f"#   {res['wall_s']:.2f} s (runs {', '.join(f'{t:.2f}' for t in res['runs_s'])})",
              file=sys.stderr, flush=True)
        res["trainer"] = LABELS[peer].format(v=versions[peer])
        peers.append(res)

    data = {w["name"]: np.load(os.path.join(out_dir, w["data"])) for w in meta["workloads"]}
    rows = []
    worst_own = 0.0
    for r in mm + peers:
        qe, te = errors(data[r["workload"]], np.load(os.path.join(out_dir, r["codebook"])))
        if "qe_own" in r:
            worst_own = max(worst_own, abs(qe - r["qe_own"]) / qe, abs(te - r["te_own"]))
        rows.append(dict(r, qe=qe, te=te))

    def online(workload):
        return next(r["wall_s"] for r in mm
                    if r["workload"] == workload and r["trainer"] == "motionmap online")

    def batch(workload, threads):
        """motionmap batch at `threads` threads, else the nearest thread count."""
        cand = [r for r in mm if r["workload"] == workload and r["trainer"] == "motionmap batch"]
        return min(cand, key=lambda r: abs(r["threads"] - threads))["wall_s"]

    lines = []
    for wl in meta["workloads"]:
        w = wl["name"]
        lines.append(f"**{w}**: {wl['n']:,} vectors × {meta['dim']}, "
                     f"{wl['nx']}×{wl['ny']} nodes, {wl['epochs']} epochs "
                     f"({wl['n'] * wl['epochs']:,} online updates)")
        lines.append("")
        lines.append("| trainer | threads | wall (s) | CPU (s) | wall ÷ motionmap online "
                     "| wall ÷ motionmap batch (same threads) | QE (body lengths) | TE |")
        lines.append("|---|---|---|---|---|---|---|---|")
        on = online(w)
        for r in rows:
            if r["workload"] != w:
                continue
            ba = batch(w, r["threads"])
            runs = len(r["runs_s"])
            wall = f"{r['wall_s']:.3f}" + ("" if runs >= 3 else f" ({runs} run)")
            flag = "" if r.get("finite", True) else " (NaN in codebook)"
            lines.append(f"| {r['trainer']}{flag} | {r['threads']} | {wall} | {r['cpu_s']:.3f} "
                         f"| {r['wall_s'] / on:.2f}× | {r['wall_s'] / ba:.2f}× "
                         f"| {r['qe']:.4f} | {r['te']:.4f} |")
        for r in rows:
            if r["workload"] == w and "bracket" in r:
                b0, b1 = r["bracket"]
                lines.append("")
                lines.append(f"Bracketed: motionmap online (2 threads, one run each) took "
                             f"{b0:.3f} s just before {r['trainer']} and {b1:.3f} s just after: "
                             f"{r['wall_s'] / ((b0 + b1) / 2):.2f}× their mean.")
        lines.append("")
    if os.path.exists(os.path.join(out_dir, "bmu.json")):
        lines.extend(bmu_table(out_dir))
        lines.append("")
    lines.append(f"QE/TE of every row computed by `peers.py errors()` (numpy, float64) on the "
                 f"trained codebook; motionmap's own `som::quantization_error` / "
                 f"`topographic_error` agree to {worst_own:.1e} (largest relative QE or "
                 f"absolute TE difference).")
    lines.append(f"Machine: {os.cpu_count()} cores, {cpu_model()}; 1-min load average "
                 f"{load_before:.2f} before the peers ran, {os.getloadavg()[0]:.2f} after; numpy "
                 f"{np.__version__}, BLAS: {blas_info()}; Python {platform.python_version()}.")
    print("\n".join(lines))


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "table":
        table(sys.argv[2])
    elif len(sys.argv) == 6 and sys.argv[1] == "one":
        one(sys.argv[2], sys.argv[3], sys.argv[4], int(sys.argv[5]))
    elif len(sys.argv) == 4 and sys.argv[1] == "bmu":
        bmu_numpy(sys.argv[2], int(sys.argv[3]))
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main()
