#!/usr/bin/env python3
"""Build ecam's SUMO networks (networks/<name>/) from their plain-XML sources.

    .venv/bin/python tools/gen_networks.py                 # regenerate every <name>.net.xml
    .venv/bin/python tools/gen_networks.py --sources       # also rewrite the sources (see below)
    .venv/bin/python tools/gen_networks.py --out-dir /tmp/n highway-3lane intersection

Coordinates are ecam's: metres, X east, Y north, and SUMO keeps them unchanged
(``--offset.disable-normalization true``). Lane width 3.6 m. Right-hand traffic, SUMO
lane 0 is the rightmost lane.

The geometry of every road lives in this file (``NETWORKS``). ``--sources`` writes, from
it, each network's ``.nod.xml``, ``.edg.xml``, ``.con.xml`` (where connections are
stated), ``.rou.xml``, ``.sumocfg`` and ``road.toml`` (the road as ecam's line charges see
it). Without ``--sources`` only netconvert runs, reading the committed sources. Edit
the geometry here, then run with ``--sources``; hand edits of the generated files are
overwritten. The readme files are written by hand.

Output is byte-identical from run to run: netconvert runs in a scratch folder on copies
of the sources (so the paths it records in the header are bare file names), and the
date in its header comment is replaced by a fixed text.

Two networks are made by netgenerate instead (``GENERATED``): ``arterial-grid`` (a 5 x 5
signalised grid of two-lane arterials with dense demand, the SUMO bridge's heavy-traffic
network) and ``spider`` (a spider-web network with sidewalks and walking areas, a test of the
road ecam derives from any network); they have no road.toml: ecam derives their road from the
.net.xml (``ecam road``).

SUMO is found through the ``sumo`` package (eclipse-sumo on PyPI): ``sumo.SUMO_HOME``.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
NETWORKS_DIR = REPO / "networks"

LANE_WIDTH = 3.6
W = LANE_WIDTH

# options given to netconvert for every network; per-network extras are in NETWORKS
COMMON_NETCONVERT = [
    "--offset.disable-normalization", "true",
    "--no-turnarounds", "true",
    "--default.lanewidth", "3.6",
]

# ---------------------------------------------------------------------------------------
# number formatting (deterministic, short)


def fnum(x: float, nd: int = 4) -> str:
    """A float as TOML/XML text: rounded to nd decimals, at least one decimal, no -0."""
    r = round(float(x), nd)
    if r == 0:
        r = 0.0
    s = f"{r:.{nd}f}".rstrip("0")
    if s.endswith("."):
        s += "0"
    return s


def fshape(points, nd: int = 4) -> str:
    return " ".join(f"{fnum(x, nd)},{fnum(y, nd)}" for x, y in points)


# ---------------------------------------------------------------------------------------
# geometry helpers


def arc(cx, cy, r, a0_deg, a1_deg, max_step):
    """Points on a circle (centre cx,cy, radius r) from angle a0 to a1 (degrees,
    maths convention), inclusive, with chord-arc length <= max_step."""
    sweep = math.radians(a1_deg - a0_deg)
    n = max(1, math.ceil(abs(sweep) * r / max_step))
    pts = []
    for i in range(n + 1):
        a = math.radians(a0_deg) + sweep * i / n
        pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    return pts


def offset_curve(fn, dfn, xs, d):
    """Points of the curve (x, fn(x)) offset by d to the LEFT of the direction of
    increasing x (d < 0: to the right)."""
    out = []
    for x in xs:
        tx, ty = 1.0, dfn(x)
        n = math.hypot(tx, ty)
        tx, ty = tx / n, ty / n
        out.append((x - d * ty, fn(x) + d * tx))
    return out


# ---------------------------------------------------------------------------------------
# network description


@dataclass
class Node:
    id: str
    x: float
    y: float
    type: str | None = None  # "traffic_light", "priority", ...
    radius: float | None = None


@dataclass
class Edge:
    id: str
    frm: str
    to: str
    lanes: int
    speed: float
    shape: list | None = None
    spread: str | None = None  # None = SUMO default "right"


@dataclass
class Network:
    name: str
    nodes: list
    edges: list
    routes: dict  # route id -> list of edge ids
    flows: dict  # route id -> vehicles per hour
    boundaries: list  # road.toml [[boundary]] tables (dicts)
    connections: list | None = None  # (from, to, fromLane, toLane); None = netconvert guesses
    netconvert: list = field(default_factory=list)  # extra options
    road_comment: str = ""


def highway(name, lanes, flow):
    """Straight eastbound highway, right edge Y=0, X -200..1200, node at X=0."""
    yc = lanes * W / 2
    return Network(
        name=name,
        nodes=[Node("W", -200, yc), Node("M", 0, yc), Node("E", 1200, yc)],
        edges=[
            Edge("hw_in", "W", "M", lanes, 33.33, spread="center"),
            Edge("hw", "M", "E", lanes, 33.33, spread="center"),
        ],
        routes={"r_east": ["hw_in", "hw"]},
        flows={"r_east": flow},
        boundaries=[
            dict(kind="line", a=(0.0, 0.0), b=(100.0, 0.0), offroad="right"),
            dict(kind="line", a=(0.0, lanes * W), b=(100.0, lanes * W), offroad="left"),
        ],
        road_comment=f"{lanes}-lane eastbound highway: right edge Y=0, left edge "
        f"Y={fnum(lanes * W)}; no charges on the lane markings.",
    )


# --- highway-merge: ramp geometry
RAMP_K = 15.0 / 200.0**2  # ramp centre line y = -1.8 - k x^2 for x in [-200, 0]
RAMP_XS = [float(x) for x in range(-200, 1, 5)]


def ramp_y(x):
    return -W / 2 - RAMP_K * x * x


def ramp_dy(x):
    return -2 * RAMP_K * x


def merge():
    ramp_centre = [(x, ramp_y(x)) for x in RAMP_XS]
    ramp_right = offset_curve(ramp_y, ramp_dy, RAMP_XS, -W / 2)
    ramp_left = offset_curve(ramp_y, ramp_dy, RAMP_XS, +W / 2)
    ramp_right[-1] = (0.0, -W)  # exact (slope 0 at x=0)
    ramp_left[-1] = (0.0, 0.0)
    outer = ramp_right + [(150.0, -W), (150.0, 0.0), (1200.0, 0.0)]
    gore = [(-200.0, 0.0), (0.0, 0.0)] + ramp_left[::-1][1:]
    return Network(
        name="highway-merge",
        nodes=[
            Node("W", -200, 2 * W),
            Node("J1", 0, 2 * W, radius=0),
            Node("J2", 150, 2 * W, radius=0),
            Node("E", 1200, 2 * W),
            Node("R", -200, ramp_y(-200)),
        ],
        # default spreadType "right": the node line Y=7.2 is the road's left edge
        edges=[
            Edge("main_in", "W", "J1", 2, 33.33),
            Edge("accel", "J1", "J2", 3, 33.33),
            Edge("main_out", "J2", "E", 2, 33.33),
            Edge("ramp", "R", "J1", 1, 27.78, shape=ramp_centre, spread="center"),
        ],
        connections=[
            ("main_in", "accel", 0, 1),
            ("main_in", "accel", 1, 2),
            ("ramp", "accel", 0, 0),
            ("accel", "main_out", 1, 0),
            ("accel", "main_out", 2, 1),
        ],
        routes={
            "r_main": ["main_in", "accel", "main_out"],
            "r_ramp": ["ramp", "accel", "main_out"],
        },
        flows={"r_main": 900, "r_ramp": 200},
        boundaries=[
            dict(kind="line", a=(0.0, 2 * W), b=(100.0, 2 * W), offroad="left"),
            dict(kind="polyline", points=outer, offroad="right"),
            dict(kind="polyline", points=gore, offroad="right"),
        ],
        road_comment="Main road Y 0..7.2 (2 lanes), acceleration lane Y -3.6..0 for X 0..150,\n"
        "# on-ramp centre line y = -1.8 - (15/200^2) x^2 for X -200..0 (tangent at X=0).\n"
        "# Boundaries: main road's left edge; outer edge of ramp + acceleration lane\n"
        "# (ramp's right border, Y=-3.6 for X 0..150, the lane's end at X=150, Y=0 to X=1200);\n"
        "# the gore between main road and ramp (main road's right edge for X<0, then back\n"
        "# along the ramp's left border; the tip at (0, 0)).",
    )


# --- intersection
IX, IY = 10.8, 14.4  # centre
ARM = 150.0


def intersection():
    x0, x1 = IX - W, IX + W  # 7.2, 14.4
    y0, y1 = IY - W, IY + W  # 10.8, 18.0
    nodes = [
        Node("C", IX, IY, type="traffic_light", radius=0),
        Node("S", IX, y0 - ARM),
        Node("N", IX, y1 + ARM),
        Node("W", x0 - ARM, IY),
        Node("E", x1 + ARM, IY),
    ]
    edges = []
    for arm in "SNWE":
        edges.append(Edge(f"{arm}2C", arm, "C", 1, 13.89))
        edges.append(Edge(f"C2{arm}", "C", arm, 1, 13.89))
    # straight and left-turn movements from every arm
    moves = {
        "S": ("N", "W"),  # northbound: straight, left (to the west)
        "N": ("S", "E"),  # southbound
        "W": ("E", "N"),  # eastbound
        "E": ("W", "S"),  # westbound
    }
    names = {"S": "south", "N": "north", "W": "west", "E": "east"}
    routes, flows = {}, {}
    for a, (straight, left) in moves.items():
        for kind, b in (("straight", straight), ("left", left)):
            rid = f"r_{names[a]}_{kind}"
            routes[rid] = [f"{a}2C", f"C2{b}"]
            flows[rid] = 120 if kind == "straight" else 40
    corners = [
        dict(kind="corner", origin=(x1, y0), dir1=(0.0, -1.0), dir2=(1.0, 0.0)),  # SE
        dict(kind="corner", origin=(x1, y1), dir1=(1.0, 0.0), dir2=(0.0, 1.0)),  # NE
        dict(kind="corner", origin=(x0, y1), dir1=(0.0, 1.0), dir2=(-1.0, 0.0)),  # NW
        dict(kind="corner", origin=(x0, y0), dir1=(-1.0, 0.0), dir2=(0.0, -1.0)),  # SW
    ]
    return Network(
        name="intersection",
        nodes=nodes,
        edges=edges,
        routes=routes,
        flows=flows,
        boundaries=corners,
        road_comment="Signalised 4-way intersection, centre (10.8, 14.4), box X 7.2..14.4, Y 10.8..18.0;\n"
        "# one corner per block (SE, NE, NW, SW), rays along the curbs away from the box.",
    )


# --- curved road
CURVE_R = 40.0  # radius of the road's centre line (between the two lanes)
CURVE_CX, CURVE_CY = 0.0, W + CURVE_R  # (0, 43.6)
CURVE_X0 = -150.0
CURVE_NORTH = 150.0  # length of the straight north of the curve


def curved_road():
    def path(r, step):
        """(-150, c.y - r) east to X=0, left arc of radius r about the curve's centre,
        straight north for 150 m."""
        pts = [(CURVE_X0, CURVE_CY - r)]
        pts += arc(CURVE_CX, CURVE_CY, r, -90.0, 0.0, step)
        pts.append((CURVE_CX + r, CURVE_CY + CURVE_NORTH))
        return pts

    centre = path(CURVE_R, 0.75)  # SUMO edge geometry, arc every ~0.7 m
    outer = path(CURVE_R + W, 2.0)  # right edge of the eastbound/northbound lane
    inner = path(CURVE_R - W, 2.0)  # left edge of the westbound/southbound lane
    return Network(
        name="curved-road",
        nodes=[Node("W", CURVE_X0, W), Node("N", CURVE_R, CURVE_CY + CURVE_NORTH)],
        edges=[
            Edge("east_north", "W", "N", 1, 13.89, shape=centre),
            Edge("south_west", "N", "W", 1, 13.89, shape=centre[::-1]),
        ],
        routes={"r_east_north": ["east_north"], "r_south_west": ["south_west"]},
        flows={"r_east_north": 300, "r_south_west": 300},
        boundaries=[
            dict(kind="polyline", points=outer, offroad="right"),
            dict(kind="polyline", points=inner, offroad="left"),
        ],
        netconvert=["--opposites.guess", "true"],
        road_comment="Two-way road, one lane each way: east from X=-150 to X=0, a 90-degree left curve\n"
        "# (centre-line radius 40 about (0, 43.6)), then north to Y=193.6. Boundaries: the outer\n"
        "# edges (radius 43.6 and 36.4 on the curve), points in the ego's direction (east then north),\n"
        "# the curve discretised every <= 2 m of arc.",
    )


def two_lane_two_way():
    return Network(
        name="two-lane-two-way",
        nodes=[Node("W", -200, W), Node("M", 0, W), Node("E", 1200, W)],
        # default spreadType "right": each direction's lane lies right of the centre line Y=3.6
        edges=[
            Edge("eb_in", "W", "M", 1, 27.78),
            Edge("eb", "M", "E", 1, 27.78),
            Edge("wb", "E", "M", 1, 27.78),
            Edge("wb_out", "M", "W", 1, 27.78),
        ],
        routes={"r_east": ["eb_in", "eb"], "r_west": ["wb", "wb_out"]},
        flows={"r_east": 300, "r_west": 300},
        boundaries=[
            dict(kind="line", a=(0.0, 0.0), b=(100.0, 0.0), offroad="right"),
            dict(kind="line", a=(0.0, 2 * W), b=(100.0, 2 * W), offroad="left"),
        ],
        netconvert=["--opposites.guess", "true"],
        road_comment="Straight two-way road: eastbound lane Y 0..3.6, westbound lane Y 3.6..7.2;\n"
        "# boundaries are the outer edges (no charge on the centre line).",
    )


NETWORKS = {
    n.name: n
    for n in [
        highway("highway-3lane", 3, 1200),
        highway("highway-2lane", 2, 800),
        merge(),
        intersection(),
        curved_road(),
        two_lane_two_way(),
    ]
}


@dataclass
class Generated:
    """A network made by netgenerate (options), with explicit routes and flows."""
    name: str
    netgenerate: list
    routes: dict = field(default_factory=dict)  # route id -> list of edge ids
    flows: dict = field(default_factory=dict)  # route id -> vehicles per hour


def arterial_grid():
    """5 x 5 junctions (A0..E4), 200 m blocks, 150 m fringe edges, two 3.2 m lanes each way,
    traffic lights; a route along every row and column in both directions and right and left
    turns at B1, with flows that keep about 600 vehicles in the network."""
    cols, rows = "ABCDE", range(5)
    routes = {}
    for r in rows:
        east = [f"left{r}A{r}"] + [f"{a}{r}{b}{r}" for a, b in zip(cols, cols[1:])] + [f"E{r}right{r}"]
        west = [f"right{r}E{r}"] + [f"{b}{r}{a}{r}" for a, b in zip(cols, cols[1:])][::-1] + [f"A{r}left{r}"]
        routes[f"r_east{r}"], routes[f"r_west{r}"] = east, west
    for i, c in enumerate(cols):
        north = [f"bottom{i}{c}0"] + [f"{c}{a}{c}{b}" for a, b in zip(rows, list(rows)[1:])] + [f"{c}4top{i}"]
        south = [f"top{i}{c}4"] + [f"{c}{b}{c}{a}" for a, b in zip(rows, list(rows)[1:])][::-1] + [f"{c}0bottom{i}"]
        routes[f"r_north{i}"], routes[f"r_south{i}"] = north, south
    # turns at B1 (the experiments' junction): from the south, right onto row 1 east and left
    routes["r_north1_right"] = ["bottom1B0", "B0B1", "B1C1", "C1D1", "D1E1", "E1right1"]
    routes["r_north1_left"] = ["bottom1B0", "B0B1", "B1A1", "A1left1"]
    flows = {rid: 800 for rid in routes if "_" not in rid[2:]}
    flows.update({"r_north1_right": 100, "r_north1_left": 100})
    return Generated(
        name="arterial-grid",
        netgenerate=[
            "--grid", "--grid.number", "5", "--grid.length", "200", "--grid.attach-length", "150",
            "--default.lanenumber", "2", "--default.lanewidth", "3.2", "--tls.guess", "true",
            "--no-turnarounds", "true",
        ],
        routes=routes,
        flows=flows,
    )


def spider():
    return Generated(
        name="spider",
        netgenerate=[
            "--spider", "--spider.arm-number", "5", "--spider.circle-number", "3",
            "--spider.space-radius", "60", "--sidewalks.guess", "true", "--walkingareas", "true",
            "--tls.guess", "true",
        ],
    )


GENERATED = {g.name: g for g in [arterial_grid(), spider()]}

# ---------------------------------------------------------------------------------------
# writers

XSI = 'xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"'
HEADER = "<!-- generated by tools/gen_networks.py (option sources); edit the script, not this file -->\n"


def schema(name):
    return f'{XSI} xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/{name}"'


def nod_xml(net: Network) -> str:
    out = ['<?xml version="1.0" encoding="UTF-8"?>', HEADER.rstrip(), f"<nodes {schema('nodes_file.xsd')}>"]
    for n in net.nodes:
        attrs = f'id="{n.id}" x="{fnum(n.x)}" y="{fnum(n.y)}"'
        if n.type:
            attrs += f' type="{n.type}"'
        if n.radius is not None:
            attrs += f' radius="{fnum(n.radius)}"'
        out.append(f"    <node {attrs}/>")
    out.append("</nodes>")
    return "\n".join(out) + "\n"


def edg_xml(net: Network) -> str:
    out = ['<?xml version="1.0" encoding="UTF-8"?>', HEADER.rstrip(), f"<edges {schema('edges_file.xsd')}>"]
    for e in net.edges:
        attrs = (
            f'id="{e.id}" from="{e.frm}" to="{e.to}" numLanes="{e.lanes}" '
            f'speed="{fnum(e.speed, 2)}" width="{fnum(W)}"'
        )
        if e.spread:
            attrs += f' spreadType="{e.spread}"'
        if e.shape:
            attrs += f' shape="{fshape(e.shape)}"'
        out.append(f"    <edge {attrs}/>")
    out.append("</edges>")
    return "\n".join(out) + "\n"


def con_xml(net: Network) -> str:
    out = ['<?xml version="1.0" encoding="UTF-8"?>', HEADER.rstrip(), f"<connections {schema('connections_file.xsd')}>"]
    for f, t, fl, tl in net.connections:
        out.append(f'    <connection from="{f}" to="{t}" fromLane="{fl}" toLane="{tl}"/>')
    out.append("</connections>")
    return "\n".join(out) + "\n"


def rou_xml(net) -> str:
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        HEADER.rstrip(),
        f"<routes {schema('routes_file.xsd')}>",
        '    <vType id="car" vClass="passenger" length="4.5" width="1.8"/>',
    ]
    for rid, edges in net.routes.items():
        out.append(f'    <route id="{rid}" edges="{" ".join(edges)}"/>')
    for rid, vph in net.flows.items():
        out.append(
            f'    <flow id="f_{rid[2:]}" type="car" route="{rid}" begin="0" end="3600" '
            f'vehsPerHour="{vph}" departLane="best" departSpeed="max"/>'
        )
    out.append("</routes>")
    return "\n".join(out) + "\n"


def sumocfg(net) -> str:
    n = net.name
    return f"""<?xml version="1.0" encoding="UTF-8"?>
{HEADER.rstrip()}
<configuration {schema('sumoConfiguration.xsd')}>
    <input>
        <net-file value="{n}.net.xml"/>
        <route-files value="{n}.rou.xml"/>
    </input>
    <time>
        <begin value="0"/>
        <end value="3600"/>
        <step-length value="0.05"/>
    </time>
</configuration>
"""


def toml_point(p):
    return f"[{fnum(p[0])}, {fnum(p[1])}]"


def road_toml(net: Network) -> str:
    out = [
        "# generated by tools/gen_networks.py --sources; edit the script, not this file",
        "# The road as ecam sees it (line charges, road-departure checks); ecam coordinates",
        "# (m, X east, Y north) = SUMO coordinates of the .net.xml beside this file.",
        f"# {net.road_comment}",
        f'name = "{net.name}"',
        f"lane_width = {fnum(W)}",
    ]
    for b in net.boundaries:
        out.append("")
        out.append("[[boundary]]")
        out.append(f'kind = "{b["kind"]}"')
        if b["kind"] == "line":
            out.append(f"a = {toml_point(b['a'])}")
            out.append(f"b = {toml_point(b['b'])}")
            out.append(f'offroad = "{b["offroad"]}"')
        elif b["kind"] == "corner":
            out.append(f"origin = {toml_point(b['origin'])}")
            out.append(f"dir1 = {toml_point(b['dir1'])}")
            out.append(f"dir2 = {toml_point(b['dir2'])}")
        elif b["kind"] == "polyline":
            out.append("points = [")
            out.extend(f"    {toml_point(p)}," for p in b["points"])
            out.append("]")
            out.append(f'offroad = "{b["offroad"]}"')
        else:
            raise ValueError(b["kind"])
    return "\n".join(out) + "\n"


def source_files(net: Network) -> dict:
    n = net.name
    files = {
        f"{n}.nod.xml": nod_xml(net),
        f"{n}.edg.xml": edg_xml(net),
        f"{n}.rou.xml": rou_xml(net),
        f"{n}.sumocfg": sumocfg(net),
        "road.toml": road_toml(net),
    }
    if net.connections is not None:
        files[f"{n}.con.xml"] = con_xml(net)
    return files


# ---------------------------------------------------------------------------------------
# netconvert


def sumo_home() -> Path:
    try:
        import sumo  # eclipse-sumo
    except ImportError:
        raise SystemExit("gen_networks.py: no 'sumo' package; run tools/setup-python.sh and use .venv/bin/python")
    return Path(sumo.SUMO_HOME)


def netconvert_args(net: Network, src_dir: Path) -> list:
    n = net.name
    args = ["--node-files", f"{n}.nod.xml", "--edge-files", f"{n}.edg.xml"]
    if (src_dir / f"{n}.con.xml").exists():
        args += ["--connection-files", f"{n}.con.xml"]
    return args + COMMON_NETCONVERT + net.netconvert + ["--output-file", f"{n}.net.xml"]


_STAMP = re.compile(r"<!-- generated on \S+ by Eclipse SUMO (netconvert|netgenerate) ([^\n]*)")


def build_net(net: Network, src_dir: Path, out_dir: Path, quiet: bool = False) -> Path:
    """Run netconvert on the sources in src_dir; write out_dir/<name>.net.xml."""
    home = sumo_home()
    exe = home / "bin" / "netconvert"
    env = dict(os.environ, SUMO_HOME=str(home))
    n = net.name
    with tempfile.TemporaryDirectory(prefix="ecam-netconvert-") as tmp:
        tmp = Path(tmp)
        for suffix in ("nod.xml", "edg.xml", "con.xml"):
            f = src_dir / f"{n}.{suffix}"
            if f.exists():
                shutil.copyfile(f, tmp / f.name)
        cmd = [str(exe)] + netconvert_args(net, tmp)
        r = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            raise SystemExit(f"netconvert failed for {n}:\n{r.stdout}{r.stderr}")
        if not quiet:
            msgs = [l for l in (r.stdout + r.stderr).splitlines() if l.strip() and l.strip() != "Success."]
            for line in msgs:
                print(f"  [{n}] {line}")
        text = (tmp / f"{n}.net.xml").read_text(encoding="utf-8")
    return write_net(n, text, out_dir)


def write_net(n: str, text: str, out_dir: Path) -> Path:
    """Write out_dir/<n>.net.xml with the date of the header replaced by a fixed text."""
    text, k = _STAMP.subn(r"<!-- generated by tools/gen_networks.py with Eclipse SUMO \1 \2", text, count=1)
    if k != 1:
        raise SystemExit(f"{n}: netconvert header not recognised; update _STAMP in {__file__}")
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / f"{n}.net.xml"
    out.write_text(text, encoding="utf-8")
    return out


def build_generated(g: Generated, out_dir: Path, quiet: bool = False) -> Path:
    """Run netgenerate; write out_dir/<name>.net.xml."""
    home = sumo_home()
    env = dict(os.environ, SUMO_HOME=str(home))
    with tempfile.TemporaryDirectory(prefix="ecam-netgenerate-") as tmp:
        cmd = [str(home / "bin" / "netgenerate")] + g.netgenerate + ["--output-file", f"{g.name}.net.xml"]
        r = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            raise SystemExit(f"netgenerate failed for {g.name}:\n{r.stdout}{r.stderr}")
        if not quiet:
            for line in (r.stdout + r.stderr).splitlines():
                if line.strip() and line.strip() != "Success.":
                    print(f"  [{g.name}] {line}")
        text = (Path(tmp) / f"{g.name}.net.xml").read_text(encoding="utf-8")
    return write_net(g.name, text, out_dir)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("names", nargs="*", help=f"networks (default: all): {', '.join([*NETWORKS, *GENERATED])}")
    ap.add_argument("--out-dir", type=Path, default=NETWORKS_DIR,
                    help="write <out-dir>/<name>/... (default: networks/)")
    ap.add_argument("--sources", action="store_true",
                    help="also (re)write the sources, routes, sumocfg and road.toml from this script")
    ap.add_argument("-q", "--quiet", action="store_true", help="do not print netconvert's warnings")
    a = ap.parse_args(argv)
    names = a.names or [*NETWORKS, *GENERATED]
    for n in names:
        if n not in NETWORKS and n not in GENERATED:
            ap.error(f"unknown network {n!r}")
    for n in names:
        if n in GENERATED:
            g = GENERATED[n]
            dst = a.out_dir / n
            dst.mkdir(parents=True, exist_ok=True)
            if a.sources and g.routes:
                (dst / f"{n}.rou.xml").write_text(rou_xml(g), encoding="utf-8")
                (dst / f"{n}.sumocfg").write_text(sumocfg(g), encoding="utf-8")
            out = build_generated(g, dst, quiet=a.quiet)
            if not a.quiet:
                print(f"{n}: {out}")
            continue
        net = NETWORKS[n]
        dst = a.out_dir / n
        dst.mkdir(parents=True, exist_ok=True)
        if a.sources:
            for fname, text in source_files(net).items():
                (dst / fname).write_text(text, encoding="utf-8")
            src = dst
        else:
            src = NETWORKS_DIR / n
        out = build_net(net, src, dst, quiet=a.quiet)
        if not a.quiet:
            print(f"{n}: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
