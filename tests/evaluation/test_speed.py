"""The bench's medians and its table as text (evaluation.speed); the measurements
themselves run in ``pcseg bench``."""

from pcseg.evaluation import speed


def test_median_ms_returns_the_last_result():
    calls = []
    ms, out = speed.median_ms(lambda: calls.append(1) or len(calls), 3)
    assert out == 3 and len(calls) == 3 and ms >= 0


def test_the_frames_are_in_the_checkout():
    assert (speed.SAMPLES / "nyu_0001" / "rgb.png").is_file()
    assert (speed.SAMPLES / "sevenscenes_3").is_dir()


def _results():
    solver = {"ms": 2.0, "energy": 10.0, "time_ratio_vs_baseline": 0.5,
              "energy_ratio_vs_baseline": 1.0}
    frame = {"pixels": 100, "stages_ms": {"solve": 1.5, "total (no read/export)": 3.0},
             "solvers": {"icm multi-scale": solver},
             "normals": {"organized_ms": 1.0, "legacy_estimate_normals_ms": 10.0,
                         "speedup": 10.0, "median_angle_between_deg": 5.0},
             "densecrf": {"available": False, "note": "pydensecrf2 not installed"}}
    step = {"label_frame_ms": 30.0, "step_ms": 35.0, "stages_ms": {"solve": 9.0},
            "energy": 12.0, "flicker": 0.01}
    return {"threads": 1, "repeats": 3, "numba": True, "peak_rss_mb": 512.0,
            "frames": {"synth 10x10": frame},
            "sequence": {"frames": 4, "source": "seq", "3 levels": step,
                         "--warm-levels 1": step},
            "scaling": {"vs_K": {2: 1.0}, "vs_levels": {1: 1.0}, "terms_ms": {"unary": 1.0}}}


def test_results_table_sections():
    text = speed.results_table(_results())
    lines = text.splitlines()
    assert lines[0].startswith("median ms per stage (sequence mode")
    assert lines[1].split() == ["stage", "synth", "10x10"]
    assert "solvers on synth 10x10:" in lines
    assert any("pydensecrf2 not installed" in line for line in lines)
    assert any(line.startswith("sequence mode, 4 consecutive frames of seq") for line in lines)
    assert "  ns per pixel (total): synth 10x10: 30000" in lines
    assert lines[-1] == ("peak RSS 512 MiB; compiled kernels: True; 33 ms budget vs "
                         "sequence-mode label_frame 30.0 ms (whole step 35.0 ms)")


def test_run_process_times_the_child_and_its_own_peak_memory():
    import sys
    run = speed.run_process([sys.executable, "-c",
                             "import sys; b = bytearray(150 * 2**20); sys.exit(3)"])
    assert run.returncode == 3 and run.seconds > 0 and 0 < run.cpu_s < 60
    assert 150 <= run.peak_rss_mb < 1000
    failed = speed.run_process([sys.executable, "-c", "import sys; sys.stderr.write('boom')"])
    assert failed.returncode == 0 and failed.stderr_tail == "boom"


def test_run_process_pins_the_child_and_its_threads():
    import os
    import sys
    cpu = max(os.sched_getaffinity(0))
    code = ("import os, sys, threading; seen = []; "
            "t = threading.Thread(target=lambda: seen.append(os.sched_getaffinity(0))); "
            "t.start(); t.join(); sys.stderr.write(repr(sorted(seen[0])))")
    run = speed.run_process([sys.executable, "-c", code], cpus={cpu})
    assert run.returncode == 0 and run.stderr_tail == repr([cpu])


def test_process_table_is_markdown_with_the_baseline_ratio_and_the_goal():
    row = {"command": "pcseg sequence x", "frames": 40, "short_s": 5.0, "long_s": 6.0,
           "first_run_s": 12.0, "first_run_extra_s": 7.0, "first_run_extra_cpu_s": 6.5,
           "per_frame_cpu_ms": 29.0, "peak_rss_mb": 500.0}
    results = {"source": "/data/sevenscenes_redkitchen", "threads": 1, "repeats": 3,
               "modes": {"segments": {**row, "per_frame_ms": 30.0, "baseline": False},
                         "structure": {**row, "per_frame_ms": 60.0, "baseline": False},
                         "map": {"skipped": "no pcseg map command"},
                         "expansion": {**row, "per_frame_ms": 600.0, "baseline": True}}}
    lines = speed.process_table(results).splitlines()
    assert "sevenscenes_redkitchen" in lines[0] and "1 thread(s)" in lines[0]
    assert lines[2].startswith("| mode | ms / frame |") and lines[3].startswith("|---|")
    assert lines[4] == "| segments | 30 (x0.05 of the baseline) ✓ | 29 | 12.0 | +7.0, +6.5 | 500 |"
    assert lines[5].startswith("| structure | 60 (x0.10 of the baseline) (goal 33) |")
    assert lines[6] == "| expansion | 600 | 29 | 12.0 | +7.0, +6.5 | 500 |"
    assert lines[-1] == "map: skipped (no pcseg map command)"


def test_process_table_has_the_first_run_on_all_cpus_where_measured():
    row = {"command": "pcseg sequence x", "frames": 40, "short_s": 5.0, "long_s": 6.0,
           "first_run_s": 12.0, "first_run_extra_s": 7.0, "first_run_extra_cpu_s": 6.5,
           "per_frame_cpu_ms": 29.0, "peak_rss_mb": 500.0, "per_frame_ms": 30.0}
    results = {"source": "/data/sevenscenes_redkitchen", "threads": 1, "repeats": 3,
               "all_cpus": 2,
               "modes": {"segments": {**row, "baseline": False, "first_run_all_cpus_extra_s": 4.5},
                         "expansion": {**row, "baseline": True}}}
    lines = speed.process_table(results).splitlines()
    assert lines[2].endswith("| peak RSS (MiB) | first-run extra on all 2 CPUs (s) |")
    assert lines[3].count("|") == lines[2].count("|")
    assert lines[4].endswith("| +7.0, +6.5 | 500 | +4.5 ✓ |")  # the 5 s goal of a first run
    assert lines[5].endswith("| 500 | |") and lines[5].count("|") == lines[2].count("|")
