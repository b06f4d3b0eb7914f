"""Open3D's plotly and dash imports wait until they are used (each case in a new process)."""

import subprocess
import sys

import pytest


def _run(code: str) -> list[str]:
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.split()


def test_pcseg_imports_open3d_without_plotly_and_dash_until_they_are_used():
    out = _run(
        "import sys, numpy as np\n"
        "import pcseg.cloud, open3d as o3d\n"
        "print('dash' in sys.modules, 'plotly' in sys.modules)\n"
        "pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.random.rand(20, 3)))\n"
        "fig = o3d.visualization.get_plotly_fig([pc])\n"
        "print(type(fig).__name__, len(fig.data), 'dash' in sys.modules)\n"
        "m = sys.modules['open3d.visualization.draw_plotly']\n"
        "print(type(m).__name__, callable(m.draw_plotly_server))\n")
    assert out == ["False", "False", "Figure", "1", "True", "module", "True"]


@pytest.mark.parametrize("attribute", ["go", "Dash"])
def test_any_other_attribute_imports_the_real_module(attribute):
    out = _run(
        "import sys, pcseg, open3d\n"
        f"getattr(sys.modules['open3d.visualization.draw_plotly'], {attribute!r})\n"
        "print(type(sys.modules['open3d.visualization.draw_plotly']).__name__,"
        " 'dash' in sys.modules)\n")
    assert out == ["module", "True"]


def test_open3d_imported_first_is_left_as_it_is():
    out = _run("import sys, open3d, pcseg.open3d_import as d\n"
               "print(d.defer_plotly(), 'dash' in sys.modules)\n")
    assert out == ["False", "True"]
