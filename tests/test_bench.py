"""The benchmark package: no import cycle, and the peers' subprocess entry point runs clean."""

import ast
import subprocess
import sys
from pathlib import Path

import bridge.bench

BENCH = Path(bridge.bench.__file__).parent


def test_bench_modules_import_only_machine_and_peers_from_their_package():
    for path in sorted(BENCH.glob("*.py")):
        if path.name == "__init__.py":
            continue
        relative = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                relative |= {node.module} if node.module else {a.name for a in node.names}
            assert not (isinstance(node, ast.ImportFrom) and node.level > 1), f"{path.name} imports outside bench"
            assert not (isinstance(node, ast.ImportFrom) and (node.module or "").startswith("bridge")), path.name
        assert relative <= {"machine", "peers"}, f"{path.name} imports {relative} from bridge.bench"


def test_each_bench_module_imports_first_without_warnings():
    for name in ("direct", "sph", "tree", "peers", "machine"):
        proc = subprocess.run([sys.executable, "-W", "error", "-c", f"import bridge.bench.{name}"],
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr


def test_peers_entry_point_runs_as_a_module_and_refuses_an_unknown_adapter():
    proc = subprocess.run([sys.executable, "-W", "error", "-m", "bridge.bench.peers", "nope", "in.npz", "out.npz",
                           "{}"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and proc.stderr.strip() == "unknown adapter 'nope'", proc.stderr
