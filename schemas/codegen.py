"""Regenerate the Python code for roboreel's own .proto files.

The generated modules are committed so that installing roboreel needs no protobuf
compiler. ``make schemas`` runs ``python -m roboreel.schemas.codegen``; the test suite
runs it with ``--check`` so that stale generated code fails CI.

protoc writes absolute imports (``from roboreel import tensor_pb2``, ``from foxglove
import Pose_pb2``) that do not exist as such in an installed roboreel; they are rewritten
to the real module paths after generation.
"""

from __future__ import annotations

import argparse
import difflib
import re
import sys
import tempfile
from pathlib import Path

PROTO_ROOT = Path(__file__).parent / "proto"
OUR_PACKAGE_DIR = PROTO_ROOT / "roboreel"
_IMPORT_REWRITES = (
    (re.compile(r"^from roboreel import (\w+_pb2)", re.M), r"from . import \1"),
    (re.compile(r"^from foxglove import (\w+_pb2)", re.M), r"from foxglove_schemas_protobuf import \1"),
)


def _foxglove_descriptor_set(path: Path) -> None:
    """Write the FileDescriptorSet of the Foxglove schemas our .proto files import.

    foxglove-schemas-protobuf ships generated code, not .proto sources, so protoc is fed
    the descriptors of the installed package instead (``--descriptor_set_in``).
    """
    import importlib
    import pkgutil

    import foxglove_schemas_protobuf
    from google.protobuf.descriptor_pb2 import FileDescriptorSet

    fds = FileDescriptorSet()
    seen: set[str] = set()

    def add(file_descriptor) -> None:
        if file_descriptor.name in seen:
            return
        seen.add(file_descriptor.name)
        for dep in file_descriptor.dependencies:
            add(dep)
        file_descriptor.CopyToProto(fds.file.add())

    for module in pkgutil.iter_modules(foxglove_schemas_protobuf.__path__):
        if module.name.endswith("_pb2"):
            add(importlib.import_module(f"foxglove_schemas_protobuf.{module.name}").DESCRIPTOR)
    path.write_bytes(fds.SerializeToString())


def _rewrite_imports(text: str) -> str:
    for pattern, replacement in _IMPORT_REWRITES:
        text = pattern.sub(replacement, text)
    return text


def generate(out_dir: Path) -> list[Path]:
    """Compile every .proto of ours into ``out_dir`` and return the files written."""
    from grpc_tools import protoc

    protos = sorted(OUR_PACKAGE_DIR.glob("*.proto"))
    with tempfile.TemporaryDirectory() as tmp:
        descriptor_set = Path(tmp) / "foxglove.binpb"
        _foxglove_descriptor_set(descriptor_set)
        raw_out = Path(tmp) / "out"
        raw_out.mkdir()
        import grpc_tools

        well_known = Path(grpc_tools.__file__).parent / "_proto"
        args = [
            "protoc",
            f"--proto_path={PROTO_ROOT}",
            f"--proto_path={well_known}",
            f"--descriptor_set_in={descriptor_set}",
            f"--python_out={raw_out}",
            f"--pyi_out={raw_out}",
            *[str(p.relative_to(PROTO_ROOT)) for p in protos],
        ]
        if protoc.main(args) != 0:
            raise RuntimeError(f"protoc failed on {PROTO_ROOT}")
        written = []
        out_dir.mkdir(parents=True, exist_ok=True)
        for generated in sorted((raw_out / "roboreel").iterdir()):
            target = out_dir / generated.name
            target.write_text(_rewrite_imports(generated.read_text()))
            written.append(target)
    return written


def stale_files() -> list[str]:
    """Names of committed generated files that differ from a fresh generation."""
    with tempfile.TemporaryDirectory() as tmp:
        fresh = {p.name: p.read_text() for p in generate(Path(tmp))}
    committed = {p.name: p.read_text() for p in OUR_PACKAGE_DIR.glob("*_pb2.py*")}
    problems = []
    for name in sorted(set(fresh) | set(committed)):
        if fresh.get(name) != committed.get(name):
            diff = difflib.unified_diff(
                committed.get(name, "").splitlines(), fresh.get(name, "").splitlines(), lineterm="", n=1
            )
            problems.append(f"{name}:\n" + "\n".join(list(diff)[:20]))
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail if the committed code is stale")
    args = parser.parse_args(argv)
    if args.check:
        problems = stale_files()
        for problem in problems:
            print(f"stale generated code: {problem}", file=sys.stderr)
        if problems:
            print("run `make schemas` and commit the result", file=sys.stderr)
        return 1 if problems else 0
    for path in generate(OUR_PACKAGE_DIR):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
