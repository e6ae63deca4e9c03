//! SUMO networks (`.net.xml`) read with quick-xml: the lanes (centre lines, widths, who may
//! drive on them) and the junction shapes, and from them the road as ecam sees it
//! ([`Net::road`], in [`derive`]): the outline of the drivable area as polylines of finite line
//! charges, off the road on their right.
//!
//! Coordinates are the network's own (the ones libsumo reports); the `netOffset` is kept for
//! reference only.

mod derive;

pub use derive::RoadWindow;

use crate::geometry::{v2, V2};
use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;
use std::path::{Path, PathBuf};

/// Errors reading a network: the file, the element and attribute, the value.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    #[error("{path}: cannot read: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: XML at byte {pos}: {msg}")]
    Xml { path: PathBuf, pos: u64, msg: String },
    #[error("{path}: <{element} id=\"{id}\"> {attribute} = {value:?}: {why}")]
    Attribute {
        path: PathBuf,
        element: &'static str,
        id: String,
        attribute: &'static str,
        value: String,
        why: &'static str,
    },
    #[error("{path}: no lanes: not a SUMO network")]
    Empty { path: PathBuf },
}

/// What a lane is for (the `function` of its edge).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaneKind {
    /// A lane of a normal edge.
    Normal,
    /// A lane inside a junction (`function="internal"`).
    Internal,
    /// A pedestrian crossing over the junction (`function="crossing"`): drawn over road.
    Crossing,
    /// A walking area of a junction (`function="walkingarea"`): its shape is the area's outline.
    WalkingArea,
}

/// One lane.
#[derive(Clone, Debug, PartialEq)]
pub struct NetLane {
    pub id: String,
    pub edge: String,
    pub index: usize,
    pub kind: LaneKind,
    pub width: f64,
    /// Allowed speed (m/s).
    pub speed: f64,
    /// Centre line (a walking area: its outline).
    pub shape: Vec<V2>,
    /// `allow` / `disallow` as written (space-separated vehicle classes), if any.
    pub allow: Option<String>,
    pub disallow: Option<String>,
    /// The junctions its edge comes from and goes to (normal edges only).
    pub from: Option<String>,
    pub to: Option<String>,
}

impl NetLane {
    /// Whether vehicles of class `vclass` may drive on it (SUMO's `allow`/`disallow`; `all` and
    /// the class itself count; crossings and walking areas are never driven on).
    pub fn allows(&self, vclass: &str) -> bool {
        if matches!(self.kind, LaneKind::Crossing | LaneKind::WalkingArea) {
            return false;
        }
        let has = |list: &str| list.split_whitespace().any(|c| c == vclass || c == "all");
        match (&self.allow, &self.disallow) {
            (Some(a), _) => has(a),
            (None, Some(d)) => !has(d),
            (None, None) => true,
        }
    }
}

/// One junction with a shape.
#[derive(Clone, Debug, PartialEq)]
pub struct NetJunction {
    pub id: String,
    /// SUMO's junction type (`priority`, `traffic_light`, `dead_end`, ...).
    pub kind: String,
    pub shape: Vec<V2>,
}

/// A SUMO network.
#[derive(Clone, Debug, PartialEq)]
pub struct Net {
    pub path: PathBuf,
    /// `netOffset` of `<location>` (informative: every coordinate here is already the network's).
    pub offset: V2,
    pub lanes: Vec<NetLane>,
    pub junctions: Vec<NetJunction>,
}

/// SUMO's vehicle classes (`vClass`, and the classes of `allow` / `disallow`), as SUMO names
/// them (src/utils/common/SUMOVehicleClass.cpp).
pub const VEHICLE_CLASSES: [&str; 34] = [
    "ignoring",
    "private",
    "emergency",
    "authority",
    "army",
    "vip",
    "pedestrian",
    "passenger",
    "hov",
    "taxi",
    "bus",
    "coach",
    "delivery",
    "truck",
    "trailer",
    "motorcycle",
    "moped",
    "bicycle",
    "evehicle",
    "tram",
    "rail_urban",
    "rail",
    "rail_electric",
    "rail_fast",
    "ship",
    "container",
    "cable_car",
    "subway",
    "aircraft",
    "wheelchair",
    "scooter",
    "drone",
    "custom1",
    "custom2",
];

/// SUMO's default lane width (m), used when a lane gives none.
pub const SUMO_LANE_WIDTH: f64 = 3.2;

impl Net {
    /// Read a `.net.xml`, or a gzipped one (`.net.xml.gz`, as osmWebWizard writes; SUMO reads
    /// both), known by its magic bytes.
    pub fn from_file(path: &Path) -> Result<Net, NetError> {
        let io = |source| NetError::Io {
            path: path.to_path_buf(),
            source,
        };
        let bytes = std::fs::read(path).map_err(io)?;
        let bytes = if bytes.starts_with(&[0x1f, 0x8b]) {
            let mut out = vec![];
            std::io::Read::read_to_end(&mut flate2::read::MultiGzDecoder::new(&bytes[..]), &mut out).map_err(io)?;
            out
        } else {
            bytes
        };
        let text = String::from_utf8(bytes).map_err(|e| io(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))?;
        Net::from_xml(&text, path)
    }

    /// Parse network XML; `path` names the source in errors.
    pub fn from_xml(text: &str, path: &Path) -> Result<Net, NetError> {
        let mut reader = Reader::from_str(text);
        let mut net = Net {
            path: path.to_path_buf(),
            offset: v2(0.0, 0.0),
            lanes: vec![],
            junctions: vec![],
        };
        // the edge being read: id, function, from and to
        let mut edge: Option<(String, LaneKind, Option<String>, Option<String>)> = None;
        loop {
            let pos = reader.buffer_position();
            let ev = reader.read_event().map_err(|e| NetError::Xml {
                path: path.to_path_buf(),
                pos,
                msg: e.to_string(),
            })?;
            let (e, empty) = match &ev {
                Event::Start(e) => (e, false),
                Event::Empty(e) => (e, true),
                Event::End(e) if e.name().as_ref() == b"edge" => {
                    edge = None;
                    continue;
                }
                Event::Eof => break,
                _ => continue,
            };
            let attrs = Attrs::read(e, path, pos)?;
            match e.name().as_ref() {
                b"location" => {
                    if let Some(o) = attrs.get("netOffset") {
                        let p = parse_points(o)
                            .filter(|p| p.len() == 1)
                            .ok_or_else(|| attrs.bad("location", "netOffset", o, "expected x,y"))?;
                        net.offset = p[0];
                    }
                }
                b"edge" => {
                    let kind = match attrs.get("function") {
                        Some("internal") => LaneKind::Internal,
                        Some("crossing") => LaneKind::Crossing,
                        Some("walkingarea") => LaneKind::WalkingArea,
                        _ => LaneKind::Normal,
                    };
                    let get = |k: &str| attrs.get(k).map(str::to_string);
                    edge = (!empty).then(|| (attrs.get("id").unwrap_or_default().to_string(), kind, get("from"), get("to")));
                }
                b"lane" => {
                    let Some((edge_id, kind, from, to)) = edge.clone() else { continue };
                    let mut lane = attrs.lane(edge_id, kind)?;
                    (lane.from, lane.to) = (from, to);
                    net.lanes.push(lane);
                }
                b"junction" => {
                    let kind = attrs.get("type").unwrap_or("unknown").to_string();
                    if kind == "internal" {
                        continue;
                    }
                    let shape = match attrs.get("shape") {
                        Some(s) => parse_points(s).ok_or_else(|| attrs.bad("junction", "shape", s, "expected x,y x,y ..."))?,
                        None => vec![],
                    };
                    net.junctions.push(NetJunction {
                        id: attrs.get("id").unwrap_or_default().to_string(),
                        kind,
                        shape,
                    });
                }
                _ => {}
            }
        }
        if net.lanes.is_empty() {
            return Err(NetError::Empty { path: path.to_path_buf() });
        }
        Ok(net)
    }

    /// The lane with this id.
    pub fn lane(&self, id: &str) -> Option<&NetLane> {
        self.lanes.iter().find(|l| l.id == id)
    }

    /// The lanes of edge `edge`, by index (lane 0 is the rightmost).
    pub fn lanes_of<'a>(&'a self, edge: &'a str) -> impl Iterator<Item = &'a NetLane> + 'a {
        self.lanes.iter().filter(move |l| l.edge == edge)
    }

    /// Bounding box of all lanes: (min, max).
    pub fn bounds(&self) -> (V2, V2) {
        let mut lo = v2(f64::INFINITY, f64::INFINITY);
        let mut hi = v2(f64::NEG_INFINITY, f64::NEG_INFINITY);
        for p in self.lanes.iter().flat_map(|l| &l.shape) {
            lo = v2(lo.x.min(p.x), lo.y.min(p.y));
            hi = v2(hi.x.max(p.x), hi.y.max(p.y));
        }
        (lo, hi)
    }
}

/// Attributes of one element, with the file and position for errors.
struct Attrs<'a> {
    list: Vec<(String, String)>,
    path: &'a Path,
}

impl<'a> Attrs<'a> {
    fn read(e: &BytesStart<'_>, path: &'a Path, pos: u64) -> Result<Attrs<'a>, NetError> {
        let mut list = vec![];
        for a in e.attributes() {
            let a = a.map_err(|err| NetError::Xml {
                path: path.to_path_buf(),
                pos,
                msg: err.to_string(),
            })?;
            let value = a.unescape_value().map_err(|err| NetError::Xml {
                path: path.to_path_buf(),
                pos,
                msg: err.to_string(),
            })?;
            list.push((String::from_utf8_lossy(a.key.as_ref()).into_owned(), value.into_owned()));
        }
        Ok(Attrs { list, path })
    }

    fn get(&self, key: &str) -> Option<&str> {
        self.list.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    fn bad(&self, element: &'static str, attribute: &'static str, value: &str, why: &'static str) -> NetError {
        NetError::Attribute {
            path: self.path.to_path_buf(),
            element,
            id: self.get("id").unwrap_or_default().to_string(),
            attribute,
            value: value.to_string(),
            why,
        }
    }

    fn number(&self, attribute: &'static str, default: Option<f64>) -> Result<f64, NetError> {
        match (self.get(attribute), default) {
            (None, Some(d)) => Ok(d),
            (None, None) => Err(self.bad("lane", attribute, "", "missing")),
            (Some(v), _) => v
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| self.bad("lane", attribute, v, "expected a number")),
        }
    }

    fn lane(&self, edge: String, kind: LaneKind) -> Result<NetLane, NetError> {
        let shape_text = self.get("shape").unwrap_or_default();
        let shape = parse_points(shape_text).ok_or_else(|| self.bad("lane", "shape", shape_text, "expected x,y x,y ..."))?;
        if shape.len() < 2 {
            return Err(self.bad("lane", "shape", shape_text, "needs at least 2 points"));
        }
        let width = self.number("width", Some(SUMO_LANE_WIDTH))?;
        if width <= 0.0 {
            return Err(self.bad("lane", "width", &width.to_string(), "must be positive"));
        }
        Ok(NetLane {
            id: self.get("id").unwrap_or_default().to_string(),
            edge,
            index: self.number("index", Some(0.0))? as usize,
            kind,
            width,
            speed: self.number("speed", Some(13.89))?,
            shape,
            allow: self.get("allow").map(str::to_string),
            disallow: self.get("disallow").map(str::to_string),
            from: None,
            to: None,
        })
    }
}

/// SUMO's `x,y[,z] x,y[,z] ...`; `None` when malformed.
fn parse_points(s: &str) -> Option<Vec<V2>> {
    s.split_whitespace()
        .map(|p| {
            let mut it = p.split(',').map(|c| c.parse::<f64>().ok().filter(|v| v.is_finite()));
            match (it.next().flatten(), it.next().flatten()) {
                (Some(x), Some(y)) => Some(v2(x, y)),
                _ => None,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests;
