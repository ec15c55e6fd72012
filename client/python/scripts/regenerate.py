#!/usr/bin/env python3
"""Regenerates the gRPC stubs in motionmap/_proto from proto/motionmap.proto with grpcio-tools.

    python scripts/regenerate.py          # rewrite the stubs
    python scripts/regenerate.py --check  # exit 1 if the committed stubs are not current

The generated `motionmap_pb2_grpc.py` imports its messages as a top-level module; the
import is rewritten to a relative one so the stubs live inside the package.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent.parent
PROTO_DIR = HERE.parent.parent / "proto"
OUT_DIR = HERE / "motionmap" / "_proto"
FILES = ("motionmap_pb2.py", "motionmap_pb2.pyi", "motionmap_pb2_grpc.py")


def generate(out: pathlib.Path) -> None:
    from grpc_tools import protoc

    code = protoc.main(
        [
            "grpc_tools.protoc",
            f"-I{PROTO_DIR}",
            f"--python_out={out}",
            f"--pyi_out={out}",
            f"--grpc_python_out={out}",
            str(PROTO_DIR / "motionmap.proto"),
        ]
    )
    if code != 0:
        raise SystemExit(f"grpc_tools.protoc failed with {code}")
    grpc_file = out / "motionmap_pb2_grpc.py"
    text = grpc_file.read_text()
    text = text.replace(
        "import motionmap_pb2 as motionmap__pb2",
        "from . import motionmap_pb2 as motionmap__pb2",
    )
    grpc_file.write_text(text)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare, do not write")
    args = parser.parse_args()
    if not args.check:
        generate(OUT_DIR)
        print(f"wrote {', '.join(FILES)} into {OUT_DIR}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        fresh = pathlib.Path(tmp)
        generate(fresh)
        stale = [
            name
            for name in FILES
            if not (OUT_DIR / name).exists()
            or (OUT_DIR / name).read_text() != (fresh / name).read_text()
        ]
    if stale:
        print(
            f"stale gRPC stubs in {OUT_DIR}: {', '.join(stale)} differ from proto/motionmap.proto; "
            "run `python client/python/scripts/regenerate.py`",
            file=sys.stderr,
        )
        return 1
    print("the gRPC stubs are current")
    return 0


if __name__ == "__main__":
    sys.exit(main())
