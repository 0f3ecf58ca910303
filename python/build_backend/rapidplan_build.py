"""PEP 517 build backend of the rapidplan Python package.

It has no build requirements (pip's isolated build environment stays empty, so nothing is
fetched): it copies rapidplan/*.py, generates the gRPC stubs rapidplan/v1/planner_pb2*.py from
../proto/rapidplan/v1/planner.proto, and zips a pure-Python wheel by hand.

The stubs come from Debian's python3-grpc-tools (`python3 -m grpc_tools.protoc`, run with -I so
that pip's isolation does not hide the system's packages), or else from protoc and
grpc_python_plugin (protobuf-compiler, protobuf-compiler-grpc).

`python3 build_backend/rapidplan_build.py DIR` lays the importable package out in DIR (the tests
use it to run against a checkout without installing).
"""

import base64
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile

NAME = "rapidplan"
HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # python/
PROTO_FILE = "rapidplan/v1/planner.proto"


def _version():
    cmake = os.path.join(HERE, "..", "CMakeLists.txt")
    try:
        with open(cmake) as f:
            match = re.search(r"project\(rapidplan VERSION ([0-9.]+)", f.read())
        if match:
            return match.group(1)
    except OSError:
        pass
    return "0.0.0"


def _proto_root():
    root = os.environ.get("RAPIDPLAN_PROTO_DIR", os.path.join(HERE, "..", "proto"))
    if not os.path.isfile(os.path.join(root, PROTO_FILE)):
        raise RuntimeError(
            "rapidplan: %s not found under %s; build from a rapidplan checkout (pip install "
            "./python) or set RAPIDPLAN_PROTO_DIR" % (PROTO_FILE, root))
    return os.path.abspath(root)


def generate_stubs(out_dir):
    """Writes rapidplan/v1/planner_pb2.py and planner_pb2_grpc.py under out_dir."""
    root = _proto_root()
    commands = [
        [sys.executable, "-I", "-m", "grpc_tools.protoc"],
        ["protoc", "--plugin=protoc-gen-grpc_python=" + (shutil.which("grpc_python_plugin") or
                                                         "/usr/bin/grpc_python_plugin")],
    ]
    errors = []
    for command in commands:
        full = command + ["-I" + root, "--python_out=" + out_dir, "--grpc_python_out=" + out_dir,
                          os.path.join(root, PROTO_FILE)]
        try:
            run = subprocess.run(full, capture_output=True, text=True)
        except OSError as e:
            errors.append("%s: %s" % (command[0], e))
            continue
        if run.returncode == 0:
            v1 = os.path.join(out_dir, "rapidplan", "v1")
            open(os.path.join(v1, "__init__.py"), "a").close()
            return
        errors.append("%s: %s" % (" ".join(command), run.stderr.strip()))
    raise RuntimeError("rapidplan: cannot generate the gRPC stubs (install python3-grpc-tools, or "
                       "protobuf-compiler and protobuf-compiler-grpc):\n  " + "\n  ".join(errors))


def build_tree(dest):
    """Lays the importable package out in dest (dest/rapidplan/...); returns dest."""
    package = os.path.join(dest, NAME)
    os.makedirs(os.path.join(package, "v1"), exist_ok=True)
    source = os.path.join(HERE, NAME)
    for name in sorted(os.listdir(source)):
        if name.endswith(".py") or name == "py.typed":
            shutil.copyfile(os.path.join(source, name), os.path.join(package, name))
    generate_stubs(dest)
    return dest


def _dist_info(directory):
    info = "%s-%s.dist-info" % (NAME, _version())
    path = os.path.join(directory, info)
    os.makedirs(path, exist_ok=True)
    with open(os.path.join(path, "METADATA"), "w") as f:
        f.write("Metadata-Version: 2.1\nName: %s\nVersion: %s\n"
                "Summary: Python client of the rapidplan planning service (gRPC, numpy)\n"
                "Requires-Python: >=3.9\n" % (NAME, _version()))
    with open(os.path.join(path, "WHEEL"), "w") as f:
        f.write("Wheel-Version: 1.0\nGenerator: rapidplan_build\nRoot-Is-Purelib: true\n"
                "Tag: py3-none-any\n")
    with open(os.path.join(path, "top_level.txt"), "w") as f:
        f.write(NAME + "\n")
    return info


def get_requires_for_build_wheel(config_settings=None):
    return []


def prepare_metadata_for_build_wheel(metadata_directory, config_settings=None):
    return _dist_info(metadata_directory)


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    with tempfile.TemporaryDirectory() as tmp:
        build_tree(tmp)
        info = _dist_info(tmp)
        wheel_name = "%s-%s-py3-none-any.whl" % (NAME, _version())
        records = []
        with zipfile.ZipFile(os.path.join(wheel_directory, wheel_name), "w",
                             zipfile.ZIP_DEFLATED) as wheel:
            for base, _, files in sorted(os.walk(tmp)):
                for name in sorted(files):
                    path = os.path.join(base, name)
                    arcname = os.path.relpath(path, tmp).replace(os.sep, "/")
                    if arcname == info + "/RECORD" or "__pycache__" in arcname:
                        continue
                    with open(path, "rb") as f:
                        data = f.read()
                    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=")
                    records.append("%s,sha256=%s,%d" % (arcname, digest.decode(), len(data)))
                    wheel.writestr(arcname, data)
            records.append(info + "/RECORD,,")
            wheel.writestr(info + "/RECORD", "\n".join(records) + "\n")
    return wheel_name


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: rapidplan_build.py DIR")
    build_tree(sys.argv[1])
