"""The SUMO networks in networks/: road.toml matches the .net.xml, the networks run
in libsumo, and tools/gen_networks.py reproduces the committed files byte for byte."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from conftest import GENERATED_NAMES, NETWORK_NAMES, NETWORKS_DIR, REPO_ROOT, TOOLS_DIR, network_dir

sumolib = pytest.importorskip("sumolib")

INSIDE_TOL = 0.05  # a lane may stick out of the road by at most this (m)
TOUCH_TOL = 0.10  # every boundary lies within this of some lane's border (m)
SAMPLE = 0.5  # sampling step along lane borders and boundaries (m)
RAY_LENGTH = 150.0  # how far the intersection's curb rays are checked (its arm length)


def test_networks_present():
    assert NETWORK_NAMES == sorted([
        "curved-road", "highway-2lane", "highway-3lane", "highway-merge", "intersection",
        "two-lane-two-way",
    ])


# ---------------------------------------------------------------------------------------
# geometry


def load_road(name):
    with open(network_dir(name) / "road.toml", "rb") as f:
        road = tomllib.load(f)
    assert road["name"] == name
    assert road["lane_width"] == pytest.approx(3.6)
    return road


def load_net(name):
    return sumolib.net.readNet(str(network_dir(name) / f"{name}.net.xml"), withInternal=True)


def sample_segment(a, b, step=SAMPLE):
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = max(1, math.ceil(np.linalg.norm(b - a) / step))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    return a + t * (b - a)


def sample_polyline(pts, step=SAMPLE):
    return np.vstack([sample_segment(pts[i], pts[i + 1], step) for i in range(len(pts) - 1)])


def lane_outline_segments(lane):
    """Segments of a lane's left and right borders (the centre line offset by half the
    width, segment by segment) and of its two end caps."""
    shape = np.asarray(lane.getShape(), float)
    hw = lane.getWidth() / 2
    segs = []
    for i in range(len(shape) - 1):
        a, b = shape[i], shape[i + 1]
        d = b - a
        L = np.linalg.norm(d)
        if L < 1e-9:
            continue
        n = np.array([-d[1], d[0]]) / L  # left normal
        segs.append((a + hw * n, b + hw * n))
        segs.append((a - hw * n, b - hw * n))
        if i == 0:
            segs.append((a + hw * n, a - hw * n))
        if i == len(shape) - 2:
            segs.append((b + hw * n, b - hw * n))
    return segs


def all_lanes(net):
    lanes = []
    for e in net.getEdges(withInternal=True):
        lanes.extend(e.getLanes())
    return lanes


def points_segments_distance(p, segs):
    """Distance from each point p[i] to the nearest of the segments."""
    a = np.array([s[0] for s in segs])[None, :, :]
    b = np.array([s[1] for s in segs])[None, :, :]
    q = p[:, None, :]
    d = b - a
    dd = np.maximum((d * d).sum(-1), 1e-18)
    t = np.clip(((q - a) * d).sum(-1) / dd, 0.0, 1.0)
    c = a + t[..., None] * d
    return np.sqrt(((q - c) ** 2).sum(-1)).min(axis=1)


def cross(u, v):
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def offroad_depth_line(p, a, b, side):
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = (b - a) / np.linalg.norm(b - a)
    s = cross(d, p - a)  # > 0: left of a->b
    return np.maximum(s if side == "left" else -s, 0.0)


def offroad_depth_polyline(p, pts, side):
    """How far each point is on the off-road side of the polyline. The side is judged at
    the point's nearest point of the polyline: by that segment's normal, or at a vertex
    by the sum of the two adjacent segments' normals (so a polyline can fold back, like
    the merge's gore). Where the nearest point is an end of the polyline and the point
    lies beyond it, the polyline says nothing (depth 0)."""
    pts = np.asarray(pts, float)
    a, b = pts[:-1], pts[1:]
    d = b - a
    L = np.sqrt((d * d).sum(-1))
    u = d / L[:, None]
    left = np.stack([-u[:, 1], u[:, 0]], axis=1)
    noff = left if side == "left" else -left  # unit normals pointing off-road
    q = p[:, None, :]
    traw = ((q - a[None]) * d[None]).sum(-1) / (L * L)[None]
    t = np.clip(traw, 0.0, 1.0)
    c = a[None] + t[..., None] * d[None]
    dist = np.sqrt(((q - c) ** 2).sum(-1))
    key = dist + 1e-9 * ((traw < 0) | (traw > 1))  # prefer interior feet on ties
    k = key.argmin(axis=1)
    idx = np.arange(len(p))
    tk = traw[idx, k]
    dk = dist[idx, k]
    nseg = len(a)
    normal = noff[k].copy()
    before = tk <= 0.0
    after = tk >= 1.0
    # at interior vertices use the pseudo-normal (sum of both segments' normals)
    m = before & (k > 0)
    normal[m] = noff[k[m]] + noff[k[m] - 1]
    m = after & (k < nseg - 1)
    normal[m] = noff[k[m]] + noff[k[m] + 1]
    vert = np.where(before, k, np.where(after, k + 1, k))
    foot = np.where((before | after)[:, None], pts[vert], c[idx, k])
    off = ((p - foot) * normal).sum(-1) > 0
    beyond = (before & (k == 0)) | (after & (k == nseg - 1))
    return np.where(off & ~beyond, dk, 0.0)


def offroad_depth_corner(p, origin, d1, d2):
    """Depth inside the convex cone between the rays origin + s d1, origin + t d2."""
    o = np.asarray(origin, float)
    d1 = np.asarray(d1, float) / np.linalg.norm(d1)
    d2 = np.asarray(d2, float) / np.linalg.norm(d2)
    m = np.array([d1, d2]).T
    st = np.linalg.solve(m, (p - o).T).T  # p - o = s d1 + t d2
    inside = (st[:, 0] > 0) & (st[:, 1] > 0)
    # distances to the two rays' lines (inside the cone the nearest boundary points are on the rays)
    r1 = np.abs(cross(d1, p - o))
    r2 = np.abs(cross(d2, p - o))
    return np.where(inside, np.minimum(r1, r2), 0.0)


def offroad_depth(p, road):
    depth = np.zeros(len(p))
    for b in road["boundary"]:
        if b["kind"] == "line":
            dep = offroad_depth_line(p, b["a"], b["b"], b["offroad"])
        elif b["kind"] == "polyline":
            dep = offroad_depth_polyline(p, b["points"], b["offroad"])
        elif b["kind"] == "corner":
            dep = offroad_depth_corner(p, b["origin"], b["dir1"], b["dir2"])
        else:
            raise AssertionError(f"unknown boundary kind {b['kind']!r}")
        depth = np.maximum(depth, dep)
    return depth


def boundary_samples(b, lane_points):
    """Points along a boundary; for lines the part along the network, for rays the
    first RAY_LENGTH metres."""
    if b["kind"] == "polyline":
        return sample_polyline(b["points"])
    if b["kind"] == "corner":
        o = np.asarray(b["origin"], float)
        rays = []
        for key in ("dir1", "dir2"):
            d = np.asarray(b[key], float) / np.linalg.norm(b[key])
            rays.append(sample_segment(o, o + RAY_LENGTH * d))
        return np.vstack(rays)
    a, bb = np.asarray(b["a"], float), np.asarray(b["b"], float)
    d = (bb - a) / np.linalg.norm(bb - a)
    # the part of the infinite line that the network covers: the span of lane-border
    # points within 1 m of it (gaps inside that span are what the caller looks for)
    near = lane_points[np.abs(cross(d, lane_points - a)) < 1.0]
    assert len(near), "no lane near the line"
    s = (near - a) @ d
    return a + np.arange(s.min(), s.max() + SAMPLE / 2, SAMPLE)[:, None] * d


@pytest.mark.parametrize("name", NETWORK_NAMES)
def test_net_uses_ecam_coordinates(name):
    net = load_net(name)
    assert tuple(net.getLocationOffset()) == (0.0, 0.0)
    for e in net.getEdges(withInternal=False):
        for lane in e.getLanes():
            assert lane.getWidth() == pytest.approx(3.6), lane.getID()


@pytest.mark.parametrize("name", NETWORK_NAMES)
def test_lanes_inside_road(name):
    """Every lane's border (normal and internal lanes) is on the road of road.toml."""
    road = load_road(name)
    net = load_net(name)
    worst = (0.0, None, None)
    for lane in all_lanes(net):
        segs = lane_outline_segments(lane)
        if not segs:
            continue
        p = np.vstack([sample_segment(a, b) for a, b in segs])
        dep = offroad_depth(p, road)
        i = int(dep.argmax())
        if dep[i] > worst[0]:
            worst = (float(dep[i]), lane.getID(), tuple(p[i]))
    assert worst[0] <= INSIDE_TOL, f"{name}: lane {worst[1]} is {worst[0]:.3f} m off-road at {worst[2]}"


@pytest.mark.parametrize("name", NETWORK_NAMES)
def test_boundaries_touch_lanes(name):
    """Every boundary of road.toml runs along the outer border of some lane."""
    road = load_road(name)
    net = load_net(name)
    segs = [s for lane in all_lanes(net) for s in lane_outline_segments(lane)]
    lane_points = np.vstack([sample_segment(a, b) for a, b in segs])
    for k, b in enumerate(road["boundary"]):
        p = boundary_samples(b, lane_points)
        assert len(p) > 10, f"{name}: boundary {k} has no part inside the network"
        dist = points_segments_distance(p, segs)
        i = int(dist.argmax())
        assert dist[i] <= TOUCH_TOL, (
            f"{name}: boundary {k} ({b['kind']}) is {dist[i]:.3f} m from every lane at {tuple(p[i])}")


def test_outer_lanes_on_expected_lines():
    """Spot checks of the documented coordinates."""
    net = load_net("highway-3lane")
    ys = sorted({round(p[1], 3) for lane in net.getEdge("hw").getLanes() for p in lane.getShape()})
    assert ys == [1.8, 5.4, 9.0]
    net = load_net("intersection")
    j = net.getNode("C")
    xs = [p[0] for p in j.getShape()]
    ys = [p[1] for p in j.getShape()]
    assert (min(xs), max(xs), min(ys), max(ys)) == pytest.approx((7.2, 14.4, 10.8, 18.0), abs=0.01)
    assert j.getType() == "traffic_light"
    net = load_net("highway-merge")
    assert [lane.getShape()[0][1] for lane in net.getEdge("accel").getLanes()] == pytest.approx([-1.8, 1.8, 5.4])


# ---------------------------------------------------------------------------------------
# libsumo: each network in its own process (libsumo runs one simulation per process)

DRIVER = Path(__file__).with_name("sumo_drive.py")


def _drive(name):
    cfg = network_dir(name) / f"{name}.sumocfg"
    env = dict(os.environ)
    try:
        import sumo

        env["SUMO_HOME"] = sumo.SUMO_HOME
    except ImportError:
        pass
    try:
        r = subprocess.run([sys.executable, str(DRIVER), str(cfg), "300"], capture_output=True,
                           text=True, timeout=120, env=env, cwd=str(REPO_ROOT))
    except subprocess.TimeoutExpired as e:
        return None, f"timed out after {e.timeout} s"
    lines = [l for l in r.stdout.splitlines() if l.startswith("RESULT ")]
    if r.returncode != 0 or not lines:
        return None, f"exit {r.returncode}\nstdout:\n{r.stdout[-3000:]}\nstderr:\n{r.stderr[-3000:]}"
    return json.loads(lines[-1][len("RESULT "):]), r.stderr


@pytest.fixture(scope="module")
def drive_results():
    pytest.importorskip("libsumo")
    with ThreadPoolExecutor(max_workers=min(3, os.cpu_count() or 1)) as ex:
        return dict(zip(NETWORK_NAMES, ex.map(_drive, NETWORK_NAMES)))


@pytest.mark.parametrize("name", NETWORK_NAMES)
def test_probe_drives_every_route(name, drive_results):
    res, log = drive_results[name]
    assert res is not None, f"{name}: libsumo run failed: {log}"
    assert res["probes"], f"{name}: no routes"
    for vid, p in res["probes"].items():
        assert p["start"] is not None, f"{name}: {vid} never entered the network"
        moved = math.dist(p["start"], p["last"])
        assert moved > 1.0, f"{name}: {vid} did not move"
        assert p["arrived"] or p["distance"] >= 100.0, f"{name}: {vid} covered only {p['distance']:.1f} m"
        # stronger than the above, and true of these roads: the probe drives its whole route
        assert p["arrived"], f"{name}: {vid} did not reach the end of {p['route']}"
    assert res["teleports"] == 0, f"{name}: {res['teleports']} teleports"
    assert res["collisions"] == 0, f"{name}: {res['collisions']} collisions"


# ---------------------------------------------------------------------------------------
# reproducibility


def _files(d: Path):
    return sorted(p.relative_to(d) for p in d.rglob("*") if p.is_file())


@pytest.mark.parametrize("sources", [False, True], ids=["net-only", "with-sources"])
def test_regeneration_is_identical(tmp_path, sources):
    cmd = [sys.executable, str(TOOLS_DIR / "gen_networks.py"), "--quiet", "--out-dir", str(tmp_path)]
    if sources:
        cmd.append("--sources")
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=str(REPO_ROOT))
    assert r.returncode == 0, r.stdout + r.stderr
    generated = _files(tmp_path)
    assert generated, "gen_networks.py wrote nothing"
    for rel in generated:
        committed = NETWORKS_DIR / rel
        assert committed.exists(), f"{rel} is generated but not in networks/"
        assert (tmp_path / rel).read_bytes() == committed.read_bytes(), f"{rel} differs from networks/{rel}"
    names = {rel.parts[0] for rel in generated}
    assert names == set(NETWORK_NAMES) | set(GENERATED_NAMES)
    assert set(GENERATED_NAMES) == {"arterial-grid", "spider"}
    nets = {rel for rel in generated if rel.name.endswith(".net.xml")}
    assert len(nets) == len(NETWORK_NAMES) + len(GENERATED_NAMES)
