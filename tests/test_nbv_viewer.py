"""log.connect streams the study to a running Rerun viewer (a local gRPC server here) and still
writes a complete run.rrd; an unreachable viewer costs a warning, not the recording."""

from __future__ import annotations

import socket

from vista.study.configs import compose
from vista.study.nbv import run
from vista.viz.readback import read_recording


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_connect_streams_to_a_viewer_and_keeps_the_file(tmp_path):
    import rerun as rr

    server = rr.RecordingStream("vista-test-viewer")
    url = server.serve_grpc(grpc_port=_free_port())  # loopback only
    cfg = compose("nbv", ["+preset=tiny", "device=cpu", "method=[random]", "log.splat=false", f"log.connect={url}"])
    run(cfg, tmp_path)
    entities = read_recording(tmp_path / "run.rrd")
    assert "world/nbv/random/selected_0/rgb" in entities and "metrics/random/psnr" in entities
