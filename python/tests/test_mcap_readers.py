"""The paper run's MCAP file read with the tools users have: the PyPI `mcap` reader with its
protobuf decoder (`mcap-protobuf-support`), and rerun 0.41's MCAP reader (`rerun mcap`)."""

import collections
import math
import os
import shutil
import subprocess
import sys

import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

import quadswarm

HERE = os.path.dirname(os.path.abspath(__file__))
PAPER = os.path.join(HERE, "..", "..", "scenarios", "paper.toml")
# rerun-sdk's CLI, on PATH or beside this interpreter (a virtual environment's bin).
_BESIDE = os.path.join(os.path.dirname(sys.executable), "rerun")
RERUN = shutil.which("rerun") or (_BESIDE if os.path.exists(_BESIDE) else None)
# CI sets this: there the check must run, not be skipped.
REQUIRE_RERUN = os.environ.get("QUADSWARM_REQUIRE_RERUN") == "1"


@pytest.fixture(scope="module")
def paper_mcap(tmp_path_factory):
    path = tmp_path_factory.mktemp("mcap") / "paper.mcap"
    summary = quadswarm.run(PAPER, mcap=path)
    return path, summary


def test_every_message_of_the_paper_run_decodes_with_its_schema(paper_mcap):
    path, summary = paper_mcap
    counts = collections.Counter()
    last_time = {}
    decoded_summary = None
    z0 = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        info = reader.get_summary()
        assert info is not None, "the file is finished (summary section)"
        for schema_id, schema in info.schemas.items():
            assert schema.encoding == "protobuf" and len(schema.data) > 0, schema.name
        for channel in info.channels.values():
            assert channel.message_encoding == "protobuf", channel.topic
            assert channel.schema_id in info.schemas, channel.topic
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            topic = channel.topic
            counts[topic] += 1
            assert message.log_time >= last_time.get(topic, 0), f"{topic}: log times go back"
            last_time[topic] = message.log_time
            if topic == "/summary":
                decoded_summary = decoded
            elif topic == "/vehicles/0/state":
                z0.append(decoded.position_m.z)
    assert sum(counts.values()) == info.statistics.message_count, "every message decoded"
    samples = 4000  # 80 s at 50 Hz
    for v in range(3):
        assert counts[f"/vehicles/{v}/state"] == samples
        assert counts[f"/vehicles/{v}/setpoint"] == samples
        assert counts[f"/vehicles/{v}/plan"] == 229  # one per planner tick, t < 80 s
    assert counts["/tf"] == samples and counts["/scene/links"] == samples
    assert counts["/scenario"] == 1 and counts["/scene/obstacles"] == 1
    assert counts["/summary"] == 1
    assert decoded_summary.scenario == summary["scenario"] == "paper"
    assert decoded_summary.vehicles == 3
    assert decoded_summary.goal_reached == summary["goal_reached"]
    assert decoded_summary.sim_time_s == summary["sim_time_s"]
    assert all(math.isfinite(z) for z in z0) and abs(z0[-1] - 3.5) < 0.5


def test_rerun_opens_the_file(paper_mcap, tmp_path):
    if RERUN is None:
        assert not REQUIRE_RERUN, "rerun-sdk 0.41 is required here (QUADSWARM_REQUIRE_RERUN=1)"
        pytest.skip("rerun (rerun-sdk 0.41) not installed")
    path, _ = paper_mcap
    version = subprocess.run([RERUN, "--version"], capture_output=True, text=True).stdout
    assert "0.41" in version, version
    check = subprocess.run([RERUN, "mcap", "check", str(path)], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    out = tmp_path / "paper.rrd"
    conv = subprocess.run(
        [RERUN, "mcap", "convert", str(path), "-o", str(out)], capture_output=True, text=True
    )
    assert conv.returncode == 0, conv.stderr
    verify = subprocess.run([RERUN, "rrd", "verify", str(out)], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stderr
