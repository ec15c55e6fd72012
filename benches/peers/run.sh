#!/usr/bin/env bash
# motionmap's SOM trainers against MiniSom and somoclu, and its BMU kernel against
# numpy/OpenBLAS, on the same vectors, in one run.
# Not part of CI. Usage: bash benches/peers/run.sh
#
# Environment (all optional):
#   PEERS_OUT              where the arrays and codebooks go (default target/peers)
#   PEERS_REPEATS          runs per timing for motionmap and somoclu (median; default 3)
#   PEERS_MINISOM_REPEATS  runs per MiniSom timing (default 1: ~1-2 minutes each)
#   PEERS_MINISOM_STOCK    0 skips the extra MiniSom row with its stock sigma decay
#   PEERS_BMU_PAIRS        back-to-back motionmap/numpy BMU pairs (default 5)
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
out="${PEERS_OUT:-$root/target/peers}"
venv="$here/.venv"
mkdir -p "$out"
out="$(cd "$out" && pwd)"

# 1. The virtualenv with the peers (kept between runs; delete .venv to rebuild it).
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import minisom, somoclu, threadpoolctl" 2>/dev/null; then
    echo "# creating $venv" >&2
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet numpy setuptools wheel minisom threadpoolctl >&2
    # No somoclu wheel for this Python: build it against the numpy installed above.
    "$venv/bin/pip" install --quiet --no-build-isolation somoclu >&2
fi

# 2. motionmap: export the vectors and the start maps, then train and time its SOMs.
cd "$root"
cargo build --release --example som_peers >&2
cargo run --quiet --release --example som_peers -- export "$out" >&2
cargo run --quiet --release --example som_peers -- train "$out" >&2
cargo run --quiet --release --example som_peers -- bmu "$out" >&2

# 3. The peers, then the table of all. OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE, where the
# machine sets them, hold back a current OpenBLAS: they are unset for this command only
# (the table's footer names the BLAS kernel threadpoolctl then saw).
# peers.py also runs som_peers itself, next to MiniSom and numpy, for same-moment ratios.
export PEERS_SOM_PEERS="${CARGO_TARGET_DIR:-$root/target}/release/examples/som_peers"
table="$(env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE "$venv/bin/python" "$here/peers.py" table "$out")"

# 4. The table, on stdout and in results.md. The commit's label is read first: `tee` truncates
# results.md (a tracked file) as the pipeline starts.
label="commit $(git rev-parse --short HEAD 2>/dev/null || echo '?')$(git diff --quiet 2>/dev/null || echo ' + uncommitted changes')"
{
    echo "# SOM peers: motionmap vs MiniSom and somoclu"
    echo
    echo "$(date -u '+%Y-%m-%d %H:%M UTC'), \`bash benches/peers/run.sh\`, $label."
    echo
    echo "$table"
} | tee "$here/results.md"
