"""The README tour through a client generated from openapi/openapi.json, unmodified.

Run by tests/contract.rs: QUAKEDRIVE_URL, QUAKEDRIVE_KEY and QUAKEDRIVE_FILES (a folder
with the tour's files: an AT2 record, a node table and three OpenSees recorder files)
are set; the generated package `quakedrive_client` is on sys.path. Every answer is read
through the generated models; an assertion names what differs.
"""

import base64
import hashlib
import hmac
import http.server
import json
import os
import queue
import sys
import threading
import time

from quakedrive_client import AuthenticatedClient
from quakedrive_client.api.bridges import create_bridge, create_bridge_model, upload_bridge_response
from quakedrive_client.api.events import get_event, get_event_bridge, post_event_records
from quakedrive_client.api.service import bridge_status, put_service, put_traffic
from quakedrive_client.api.webhooks import create_subscription
from quakedrive_client.api.ground_motions import upload_ground_motion
from quakedrive_client.api.simulations import result, status, submit
from quakedrive_client.api.studies import (
    get_study,
    study_curves,
    study_history,
    study_history_csv,
    study_plot,
    study_ranking,
    study_runs,
    submit_study,
)
from quakedrive_client.models import (
    Axis,
    BridgeModelCreated,
    BridgeOutcome,
    BridgeOut,
    BridgeResponseFiles,
    BridgeResponseOut,
    EventFiles,
    EventOut,
    ExplicitRun,
    FieldRefType1,
    GroundMotionOut,
    HistoryColumns,
    JobOut,
    JobState,
    NamedSupport,
    NewSubscription,
    PaperStudy,
    Problem,
    Section,
    ServiceOut,
    ServiceRequest,
    SimulationRequest,
    SimulationResult,
    StudyCurves,
    StudyHistory,
    StudyRanking,
    StudyRequest,
    StudyRunsPage,
    StatusOut,
    SubscriptionCreated,
    SupportType0,
    SupportType0Type,
    SupportType1,
    SupportType1Type,
    TrafficOut,
    TrafficRequest,
    Travel,
    ViaductRequest,
    ViaductSpec,
    VehicleRun,
)
from quakedrive_client.types import File

BASE = os.environ["QUAKEDRIVE_URL"]
KEY = os.environ["QUAKEDRIVE_KEY"]
FILES = os.environ["QUAKEDRIVE_FILES"]


def step(text):
    print(f"tour: {text}", flush=True)


def expect(answer, status_code, model):
    assert answer.status_code == status_code, (
        f"expected {status_code}, got {answer.status_code}: {answer.content[:400]!r}"
    )
    assert isinstance(answer.parsed, model), f"expected a {model.__name__}: {answer.parsed!r}"
    return answer.parsed


def file(name, mime="application/octet-stream"):
    return File(payload=open(os.path.join(FILES, name), "rb"), file_name=name, mime_type=mime)


def wait(get, job_id, what):
    start = time.monotonic()
    while True:
        job = expect(get.sync_detailed(job_id, client=client), 200, JobOut)
        if job.state == JobState.SUCCEEDED:
            return job
        assert job.state not in (JobState.FAILED, JobState.CANCELLED), f"{what}: {job.state} {job.error}"
        assert time.monotonic() - start < 120, f"{what} still {job.state} after 120 s"
        time.sleep(0.1)


client = AuthenticatedClient(base_url=BASE, token=KEY, timeout=60.0)

step("upload the AT2 record, one component on the three deck axes")
gm = expect(
    upload_ground_motion.sync_detailed(
        client=client,
        body=file("RSN6_IMPVALL.I_I-ELC180.AT2"),
        axes="X=#1,Y=#1,Z=0.667*#1",
        name="elcentro",
    ),
    201,
    GroundMotionOut,
)
assert gm.ground_motion.name == "elcentro"
assert gm.ground_motion.samples == 1500, gm.ground_motion
assert gm.measures.pga_m_s2 > 0.5, gm.measures
assert gm.measures.jma_class is not None, gm.measures

step("the bridge: its node table")
bridge = expect(
    create_bridge.sync_detailed(client=client, body=file("nodes.csv"), name="my-bridge"),
    201,
    BridgeOut,
)
assert bridge.bridge.nodes == 9 and abs(bridge.bridge.length_m - 400.0) < 1e-9, bridge.bridge
assert [n.id for n in bridge.deck_nodes][:2] == ["101", "102"], bridge.deck_nodes

step("its deck response: the three OpenSees recorder files")
br = expect(
    upload_bridge_response.sync_detailed(
        client=client,
        body=BridgeResponseFiles(
            x=file("deck_accel_X.out"), y=file("deck_accel_Y.out"), z=file("deck_accel_Z.out")
        ),
        ground_motion=gm.ground_motion.id,
        bridge=bridge.bridge.id,
    ),
    201,
    BridgeResponseOut,
)
assert br.bridge_response.nodes == 9 and br.bridge_response.steps == 1500, br.bridge_response
assert br.bridge_response.bridge_id == bridge.bridge.id

step("a car at 20 m/s from deck node 1")
field = FieldRefType1(ground_motion=gm.ground_motion.id, bridge_response=br.bridge_response.id)
job = expect(
    submit.sync_detailed(
        client=client,
        body=SimulationRequest(
            field=field,
            vehicles=[VehicleRun(vehicle="car", speed_m_s=20.0, origin_node=1, label="plate 1234")],
        ),
    ),
    202,
    JobOut,
)
assert job.kind == "simulation" and job.links.result, job
wait(status, job.id, "the simulation")
answer = expect(result.sync_detailed(job.id, client=client), 200, SimulationResult)
run = answer.runs[0]
assert run.label == "plate 1234" and run.vehicle == "car" and run.origin_node == 1, run
assert run.speed_m_s == 20.0 and run.origin_chainage_m == 0.0, run
headline = run.summary.max_lateral_displacement_window.value
# A 0.25 g record amplified up to 2.5 times on the deck moves a car sideways by
# centimetres to decimetres, not by nothing and not off the bridge (as tests/service.rs).
assert 1e-3 < headline < 2.0, run.summary
assert abs(run.measures.max_lateral_displacement_m - headline) < 1e-15
assert abs(run.measures.margin_m - (run.measures.lane_limit_m - headline)) < 1e-12
assert run.measures.on_deck_in_window, run.measures
step(f"headline: {headline:.4f} m in the window, margin {run.measures.margin_m:.3f} m")

step("the paper's Fig. 6 study on the bundled example, with one run's time histories")
study = expect(
    submit_study.sync_detailed(
        client=client,
        body=StudyRequest(paper=PaperStudy.FIG6, history=StudyHistory(runs=[3], decimation=4)),
    ),
    202,
    JobOut,
)
assert study.kind == "study" and study.runs_total == 321, study
wait(get_study, study.id, "the study")
curves = expect(study_curves.sync_detailed(study.id, client=client, axis="speed"), 200, StudyCurves)
assert curves.runs_done == 321 and len(curves.curves) == 3, (curves.runs_done, len(curves.curves))
assert {c.vehicle for c in curves.curves} == {"car", "bus", "truck"}
assert all(len(c.points) == 16 for c in curves.curves)
ranking = expect(study_ranking.sync_detailed(study.id, client=client), 200, StudyRanking)
assert len(ranking.ranking) + len(ranking.off_deck) == 321
margins = [r.margin_m for r in ranking.ranking]
assert margins == sorted(margins), "ranked by margin"
page = expect(study_runs.sync_detailed(study.id, client=client, limit=2), 200, StudyRunsPage)
assert [r.run for r in page.runs] == [0, 1] and page.next_after == 1, page

step("a plot and a CSV history")
# A plot is a file of either format: SVG or PNG by its name's extension.
plot = study_plot.sync_detailed(study.id, "speed.svg", client=client)
assert plot.status_code == 200 and isinstance(plot.parsed, File), plot.content[:200]
assert plot.parsed.payload.read().startswith(b"<svg"), plot.content[:200]
png = study_plot.sync_detailed(study.id, "risk-map.png", client=client)
assert png.status_code == 200 and png.headers["content-type"] == "image/png", png.content[:200]
assert png.parsed.payload.read()[:8] == b"\x89PNG\r\n\x1a\n"
columns = expect(
    study_history.sync_detailed(study.id, 3, client=client, channels="lat_disp_rel_m"),
    200,
    HistoryColumns,
)
assert len(columns.t_s) > 100 and "lat_disp_rel_m" in columns.additional_properties, columns
csv = study_history_csv.sync_detailed(study.id, 3, client=client, channels="lat_disp_rel_m")
assert csv.status_code == 200 and isinstance(csv.parsed, str), csv.content[:200]
assert csv.parsed.splitlines()[0] == "t_s,lat_disp_rel_m", csv.parsed[:100]
assert len(csv.parsed.splitlines()) == len(columns.t_s) + 1

step("operations: a bridge in service, its traffic, a signed webhook, an event with its record")
got = queue.Queue()


class Hook(http.server.BaseHTTPRequestHandler):
    def do_POST(self):
        body = self.rfile.read(int(self.headers["content-length"]))
        got.put(({k.lower(): v for k, v in self.headers.items()}, body))
        self.send_response(200)
        self.send_header("content-length", "0")
        self.end_headers()

    def log_message(self, *args):
        pass


hook = http.server.HTTPServer(("127.0.0.1", 0), Hook)
threading.Thread(target=hook.serve_forever, daemon=True).start()


def verify(secret, headers, body: bytes) -> bool:
    """docs/operations.md's receiver check, as written there."""
    key = base64.b64decode(secret.removeprefix("whsec_"))
    msg_id, ts = headers["webhook-id"], headers["webhook-timestamp"]
    if abs(time.time() - int(ts)) > 300:
        return False
    mac = base64.b64encode(hmac.new(key, f"{msg_id}.{ts}.".encode() + body, hashlib.sha256).digest()).decode()
    return any(hmac.compare_digest(mac, s.removeprefix("v1,")) for s in headers["webhook-signature"].split() if s.startswith("v1,"))


spans = [40.0, 60.0, 40.0]
model = expect(
    create_bridge_model.sync_detailed(
        client=client,
        name="three spans",
        body=ViaductRequest(
            viaduct=ViaductSpec(
                spans_m=spans,
                section=Section(e_pa=3.3e10, g_pa=1.4e10, a_m2=7.5, i_y_m4=6.0, i_z_m4=60.0, j_m4=12.0),
                mass_kg_m=20000.0,
                supports=[
                    SupportType1(type_=SupportType1Type.ROLLER),
                    SupportType0(type_=SupportType0Type.PINNED),
                    SupportType0(type_=SupportType0Type.PINNED),
                    SupportType1(type_=SupportType1Type.ROLLER),
                ],
            )
        ),
    ),
    201,
    BridgeModelCreated,
)
bridge = model.bridge_model.bridge_id
supports = [NamedSupport(name=n, chainage_m=x) for n, x in [("A1", 0.0), ("P1", 40.0), ("P2", 100.0), ("A2", 140.0)]]
service = expect(
    put_service.sync_detailed(bridge, client=client, body=ServiceRequest(bridge_model=model.bridge_model.id, supports=supports)),
    200,
    ServiceOut,
)
assert [s.name for s in service.sections] == ["A1-P1", "P1-P2", "P2-A2"], service.sections
vehicles = [
    ExplicitRun(label=f"plate {i}", vehicle=["car", "bus", "truck"][i % 3], chainage_m=5.0 + 13.0 * i,
                speed_m_s=15.0 + i, lane_offset_m=1.75, travel=Travel.INCREASING_CHAINAGE)
    for i in range(10)
]
traffic = expect(put_traffic.sync_detailed(bridge, client=client, body=TrafficRequest(vehicles=vehicles)), 200, TrafficOut)
assert traffic.count == 10, traffic
sub = expect(
    create_subscription.sync_detailed(
        client=client,
        body=NewSubscription(url=f"http://127.0.0.1:{hook.server_port}/hook", events=["event.assessed"]),
    ),
    201,
    SubscriptionCreated,
)
assert sub.secret.startswith("whsec_"), sub
with open(os.path.join(FILES, "RSN6_IMPVALL.I_I-ELC180.AT2"), "rb") as f:
    record = File(payload=f, file_name="RSN6_IMPVALL.I_I-ELC180.AT2")
    event = expect(
        post_event_records.sync_detailed(
            client=client,
            body=EventFiles(record=[record]),
            origin_time="2026-12-18T05:46:52+09:00",
            axes="X=#1,Y=#1,Z=0.667*#1",
            sweeps=PaperStudy.SPEED_SWEEP,
        ),
        202,
        JobOut,
    )
assert event.kind == "event", event
headers, body = got.get(timeout=120)
assert verify(sub.secret, headers, body), headers
delivery = json.loads(body)
assert delivery["type"] == "event.assessed" and delivery["data"]["event"] == event.id, delivery
level = delivery["data"]["bridges"][0]["level"]
assessed = expect(get_event.sync_detailed(event.id, client=client), 200, EventOut)
outcome = assessed.bridges[0].outcome
assert assessed.delivered and outcome.level == level, assessed
assert {v.label for v in outcome.vehicles} | set(outcome.off_deck) <= {v.label for v in vehicles}
status_now = expect(bridge_status.sync_detailed(bridge, client=client), 200, StatusOut)
assert status_now.event == event.id and status_now.level == level, status_now
step(f"event {event.id}: advice {level} ({len(outcome.reasons)} reasons), pushed and verified")
ranked = expect(get_event_bridge.sync_detailed(event.id, bridge, client=client), 200, BridgeOutcome)
assert len(ranked.sweeps) == 3, ranked.sweeps
for curve in ranked.sweeps:
    assert curve.axis == Axis.SPEED_M_S and [p.x for p in curve.points] == [2.0 * k for k in range(16)], curve
    assert all(p.max_lateral_displacement_m >= 0 for p in curve.points), curve
step(f"its speed sweep: {', '.join(c.vehicle for c in ranked.sweeps)}, 16 speeds each")

step("a bad key: a typed problem")
stranger = AuthenticatedClient(base_url=BASE, token="qd_not-a-key")
bad = expect(status.sync_detailed(job.id, client=stranger), 401, Problem)
assert bad.status == 401 and bad.title == "Unauthorized", bad

step("done")
sys.exit(0)
