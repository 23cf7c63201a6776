"""The soak with faults, scaled down for CI (the README's "Soak with faults" runs it for 10 minutes):
60 s with the rig restarted every 15 s, one router kill and restart, one twin restart and two
bursts of malformed and replayed payloads (tests/python/soak.py)."""

from __future__ import annotations

import json

from soak import Soak, summary_lines


def test_a_60_s_soak_with_faults_loses_nothing_unaccounted_and_recovers(tmp_path):
    report = Soak(seconds=60, rig_period=15, out=tmp_path, router_down=2.0, twin_down=1.0).run()
    (tmp_path / "report.json").write_text(json.dumps(report, indent=1))
    why = "\n".join(summary_lines(report)) + f"\nreport: {tmp_path / 'report.json'}"
    kinds = sorted({f["kind"] for f in report["faults"]})
    assert kinds == ["burst", "rig", "router", "twin"], why
    assert len([f for f in report["faults"] if f["kind"] == "rig"]) == 3, why
    assert report["crashes"] == [], why
    for name, check in report["checks"].items():
        assert check, f"{name} failed\n{why}"
    # the bursts reached the rig: it counted and ignored them
    assert report["rig_commands"]["malformed_ignored"] > 0, why
    assert report["rig_commands"]["out_of_order_ignored"] > 0, why
    assert report["ok"], why
