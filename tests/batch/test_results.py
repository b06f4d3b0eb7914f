"""``pcseg batch`` results file: append-only JSON lines that survive a killed run."""

import json

from pcseg import batch


def test_results_file_partial_last_line(tmp_path):
    path = tmp_path / batch.RESULTS
    good = {"id": "a", "status": "done", "hash": "h"}
    path.write_text(json.dumps(good) + "\n" + "not json\n" + '{"id": "b", "sta')
    assert batch.read_results(path) == [good]
    log = batch.ResultsLog(path)  # cuts the partial line before appending
    log.append({"id": "b", "status": "failed"})
    log.close()
    assert [r["id"] for r in batch.read_results(path)] == ["a", "b"]
    assert path.read_text().endswith('"failed"}\n')
