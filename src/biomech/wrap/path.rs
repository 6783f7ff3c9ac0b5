//! A muscle path over its wrap objects with OpenSim's semantics
//! (`GeometryPath::applyWrapObjects`, OpenSim 4.6), for the `.osim` import.
//!
//! The path is a list of fixed points (the active path points, in one frame, e.g. ground) and
//! its wrap objects in PathWrapSet order. Each wrap object, in turn:
//!
//! * removes its own tangent points from the current path (from a previous pass);
//! * if it is active, tries every segment of the current path between its range's first and
//!   last point, skipping a segment whose two ends are the tangent points of one (other) wrap
//!   object; the segments' ends can be other wrap objects' tangent points;
//! * takes the first segment it wraps mandatorily (the straight segment crosses it), else the
//!   forced wrap ([`WrapAction::Forced`]) that lengthens its segment least;
//! * inserts its two tangent points into that segment.
//!
//! With one wrap object that is done once. With several OpenSim repeats the whole pass up to
//! 8 times, until the path length changes by less than 0.5 mm; after the first pass, if the
//! first object did not wrap and the second had an end point inside it, the two swap places
//! in the order. The path length is the sum of the straight pieces and of the surface
//! lengths between each wrap object's tangent points.
//!
//! A cylinder on a path with other wrap objects gets OpenSim's tangent-point refinement
//! ([`CylinderTangents::OpenSim`] with `single` false), as in OpenSim. Cylinders and
//! ellipsoids can instead take the shortest path ([`CylinderWrap::Shortest`],
//! [`EllipsoidWrap::Shortest`]) with OpenSim's choices otherwise.
//!
//! [`wrap_path`] gives the path of the final pass. [`wrap_path_as_opensim`] reproduces what
//! OpenSim 4.6 reports (to 1e-6 m on the 1570 cases of tests/osim_wrap.rs), which differs in
//! two ways: on paths with several wrap objects OpenSim keeps the tangent points' ground
//! positions from their first pass (a stale cache) and uses them for the straight pieces, for
//! its test of convergence and in the report of the path (up to 8 mm for the Lai–Uhlrich
//! gastrocnemii); and a cylinder's long wrap can turn once too often (up to 44 mm for the
//! DAS3 pronator quadratus).
//!
//! Example: a path from (−2, 0.2, 0) to (2, 0.2, 0) over a unit sphere at the origin.
//!
//! ```
//! use ocp::biomech::wrap::path::{wrap_path, Element, PathWrap, Shape};
//! use ocp::biomech::wrap::Quadrant;
//! let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
//! let sphere = PathWrap {
//!     shape: Shape::Sphere { radius: 1.0 },
//!     quadrant: Quadrant::All,
//!     active: true,
//!     origin: [0.0; 3],
//!     rotation: identity,
//!     range: Some((0, 1)),
//! };
//! let path = wrap_path(&[[-2.0, 0.2, 0.0], [2.0, 0.2, 0.0]], &[sphere]);
//! assert_eq!(path.elements, [Element::Point(0), Element::Wrap(0), Element::Point(1)]);
//! assert!(path.length > 4.0);
//! ```

use super::{
    cylinder_wrap, ellipsoid_plane_wrap, ellipsoid_wrap, sphere_wrap, CylinderTangents,
    PlaneMethod, Quadrant, Tangents, WrapAction,
};
use crate::biomech::vec3::{self, M3, V3};
use num_dual::DualNum;

/// A wrap object's shape and dimensions in its own frame (centre at the origin, a cylinder's
/// axis along z, an ellipsoid's radii along x, y, z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// OpenSim's WrapSphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// OpenSim's WrapCylinder, centred on its origin.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length along the axis (m).
        length: f64,
        /// How the path over it is found.
        wrap: CylinderWrap,
    },
    /// OpenSim's WrapEllipsoid.
    Ellipsoid {
        /// Radii along x, y, z (m).
        radii: [f64; 3],
        /// How the path over it is found.
        wrap: EllipsoidWrap,
    },
}

/// How a path over a cylinder is found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CylinderWrap {
    /// OpenSim's tangent points ([`CylinderTangents::OpenSim`]).
    OpenSim,
    /// The shortest helix for OpenSim's side and turn ([`CylinderTangents::Shortest`]).
    Shortest,
}

/// How a path over an ellipsoid is found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EllipsoidWrap {
    /// OpenSim's: in a wrapping plane chosen by the PathWrap's method
    /// ([`ellipsoid_plane_wrap`]).
    Plane(PlaneMethod),
    /// The shortest path (a geodesic between the tangent points, [`ellipsoid_wrap`]).
    Shortest,
}

/// One PathWrap of a path: its wrap object, posed in the path's frame, and its range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathWrap<D> {
    /// The wrap object's shape.
    pub shape: Shape,
    /// Its quadrant.
    pub quadrant: Quadrant,
    /// OpenSim's `active`: an inactive object wraps nothing.
    pub active: bool,
    /// The wrap frame's origin in the path's frame.
    pub origin: V3<D>,
    /// The wrap frame's rotation in the path's frame: its columns are the wrap frame's axes.
    pub rotation: M3<D>,
    /// The first and last of the path's points it may wrap between (indices into the point
    /// list): OpenSim's PathWrap `range` (1-based path-point indices, -1 for the first or last
    /// point) moved to the first active point at or after its start and the last at or before
    /// its end. `None` when the range holds no active point: OpenSim then stops wrapping the
    /// whole path there (wrap objects after this one are not applied).
    pub range: Option<(usize, usize)>,
}

/// An element of the wrapped path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Element {
    /// The fixed point with this index.
    Point(usize),
    /// Both tangent points of the wrap object with this index (its r1, the surface, its r2).
    Wrap(usize),
}

/// The result of [`wrap_path`].
#[derive(Debug, Clone, PartialEq)]
pub struct WrappedPath<D> {
    /// The total length.
    pub length: D,
    /// The path in order: fixed points and wraps.
    pub elements: Vec<Element>,
    /// Per wrap object: its tangent points in the path's frame and its surface length, when
    /// it wraps (with OpenSim's stale cache, the tangent points OpenSim reports).
    pub tangents: Vec<Option<Tangents<D>>>,
    /// With OpenSim's stale cache only (else None: they are `tangents`): per wrap object the
    /// tangent points of the final pass. OpenSim takes the pieces' directions from
    /// `tangents` and applies the forces and velocities at these.
    pub final_tangents: Option<Vec<Option<Tangents<D>>>>,
}

/// A node of the current path: a fixed point, or a wrap object's first or second tangent
/// point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Node {
    Point(usize),
    First(usize),
    Second(usize),
}

impl Node {
    fn wrap(self) -> Option<usize> {
        match self {
            Node::Point(_) => None,
            Node::First(k) | Node::Second(k) => Some(k),
        }
    }
}

fn re<D: DualNum<Primitive = f64> + Copy>(v: &V3<D>) -> [f64; 3] {
    v.map(|x| x.re())
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>()).sqrt()
}

/// Wraps the segment a → b (path frame) over wrap object `w`: the action and the tangent
/// points in the path frame.
fn wrap_segment<D: DualNum<Primitive = f64> + Copy>(
    w: &PathWrap<D>,
    a: V3<D>,
    b: V3<D>,
    single: bool,
    as_opensim: bool,
) -> (WrapAction, Option<Tangents<D>>) {
    let local = |x: V3<D>| vec3::mul_t(&w.rotation, vec3::sub(x, w.origin));
    let (pa, pb) = (local(a), local(b));
    let (action, t) = match w.shape {
        Shape::Sphere { radius } => sphere_wrap(pa, pb, radius, w.quadrant),
        Shape::Cylinder {
            radius,
            length,
            wrap,
        } => {
            let how = match wrap {
                CylinderWrap::OpenSim => CylinderTangents::OpenSim {
                    single,
                    long_turn_as_opensim: as_opensim,
                },
                CylinderWrap::Shortest => CylinderTangents::Shortest,
            };
            cylinder_wrap(pa, pb, radius, length, w.quadrant, how)
        }
        Shape::Ellipsoid {
            radii,
            wrap: EllipsoidWrap::Plane(m),
        } => ellipsoid_plane_wrap(pa, pb, radii, w.quadrant, m),
        Shape::Ellipsoid {
            radii,
            wrap: EllipsoidWrap::Shortest,
        } => ellipsoid_wrap(pa, pb, radii, w.quadrant),
    };
    let global = |x: V3<D>| vec3::add(w.origin, vec3::mul(&w.rotation, x));
    (
        action,
        t.map(|t| Tangents {
            r1: global(t.r1),
            r2: global(t.r2),
            surface: t.surface,
        }),
    )
}

/// The current path's state during [`wrap_path`].
struct Current<'a, D> {
    points: &'a [V3<D>],
    nodes: Vec<Node>,
    tangents: Vec<Option<Tangents<D>>>,
    /// With OpenSim's stale cache: each wrap object's tangent points as they were when first
    /// located in the path's frame (OpenSim's `Point::getLocationInGround` cache, which
    /// `PathWrapPoint::setLocation` does not invalidate).
    stale: Option<Vec<[Option<V3<D>>; 2]>>,
}

impl<D: DualNum<Primitive = f64> + Copy> Current<'_, D> {
    /// A node's current position (what the wrap objects see).
    fn position(&self, n: Node) -> V3<D> {
        match n {
            Node::Point(i) => self.points[i],
            Node::First(k) => self.tangents[k].expect("wrap in the path").r1,
            Node::Second(k) => self.tangents[k].expect("wrap in the path").r2,
        }
    }

    /// A node's position as the length sees it: the current one, or with the stale cache the
    /// first one ever asked for.
    fn located(&mut self, n: Node) -> V3<D> {
        let fresh = self.position(n);
        match (n, self.stale.as_mut()) {
            (Node::First(k), Some(c)) => *c[k][0].get_or_insert(fresh),
            (Node::Second(k), Some(c)) => *c[k][1].get_or_insert(fresh),
            _ => fresh,
        }
    }

    fn remove(&mut self, k: usize) {
        self.nodes.retain(|n| n.wrap() != Some(k));
        self.tangents[k] = None;
    }

    fn length(&mut self) -> D {
        let mut l = D::zero();
        for j in 1..self.nodes.len() {
            let (a, b) = (self.nodes[j - 1], self.nodes[j]);
            l += match (a, b) {
                (Node::First(i), Node::Second(k)) if i == k => {
                    self.tangents[k].expect("wrap in the path").surface
                }
                _ => vec3::norm(vec3::sub(self.located(b), self.located(a))),
            };
        }
        l
    }

    /// One wrap object's turn: wraps the best segment of its range; its action (OpenSim's
    /// `result[i]`: the last segment's, or the mandatory one's), or `None` when its range
    /// has no active point (OpenSim stops the whole path there).
    fn apply(&mut self, k: usize, w: &PathWrap<D>, single: bool) -> Option<WrapAction> {
        self.remove(k);
        if !w.active {
            return Some(WrapAction::NoWrap);
        }
        let (first, last) = w.range?;
        let at = |i: usize| self.nodes.iter().position(|n| *n == Node::Point(i));
        let (start, end) = (at(first)?, at(last)?);
        let mut result = WrapAction::NoWrap;
        let mut best: Option<(usize, Tangents<D>)> = None;
        let mut least = f64::INFINITY;
        for j in start..end {
            let (n1, n2) = (self.nodes[j], self.nodes[j + 1]);
            if n1.wrap().is_some() && n1.wrap() == n2.wrap() {
                continue;
            }
            let (a, b) = (self.position(n1), self.position(n2));
            let (action, t) = wrap_segment(w, a, b, single, self.stale.is_some());
            result = action;
            match (action, t) {
                (WrapAction::Mandatory, Some(t)) => {
                    best = Some((j + 1, t));
                    break;
                }
                (WrapAction::Forced, Some(t)) => {
                    // OpenSim's calcPathLengthChange, with the ends as the length sees them
                    let (ar, br) = (re(&self.located(n1)), re(&self.located(n2)));
                    let change = dist(&ar, &re(&t.r1)) + t.surface.re() + dist(&re(&t.r2), &br)
                        - dist(&ar, &br);
                    if change < least {
                        least = change;
                        best = Some((j + 1, t));
                    }
                }
                _ => {}
            }
        }
        if let Some((at, t)) = best {
            self.tangents[k] = Some(t);
            self.nodes.insert(at, Node::First(k));
            self.nodes.insert(at + 1, Node::Second(k));
        }
        Some(result)
    }
}

/// The path through `points` (in one frame) over `wraps` (posed in that frame), with
/// OpenSim's semantics (see the module documentation): its length, its elements in order and
/// each wrap object's tangent points, all from the final pass. Generic over dual numbers:
/// the choices (which segment, which side) are made on the values.
pub fn wrap_path<D: DualNum<Primitive = f64> + Copy>(
    points: &[V3<D>],
    wraps: &[PathWrap<D>],
) -> WrappedPath<D> {
    run(points, wraps, false)
}

/// [`wrap_path`] as OpenSim 4.6 computes and reports it, artefacts included. A cylinder's
/// long wrap turns by OpenSim's 2π − θ ([`CylinderTangents::OpenSim`]). On a path with
/// two or more wrap objects OpenSim's length adds the surface lengths of the final pass to
/// straight pieces whose wrap-object ends are where those tangent points were when first
/// located in ground (usually the first pass; `Point::getLocationInGround` caches them and
/// `PathWrapPoint::setLocation` does not clear that cache), and `getCurrentPath` reports
/// those first tangent points. The same stale positions enter OpenSim's test for the end of
/// the passes and its comparison of forced wraps. For comparing with OpenSim's numbers; the length is not that of a path.
pub fn wrap_path_as_opensim<D: DualNum<Primitive = f64> + Copy>(
    points: &[V3<D>],
    wraps: &[PathWrap<D>],
) -> WrappedPath<D> {
    run(points, wraps, true)
}

/// [`wrap_path`] with its passes over several wrap objects repeated until the length settles
/// to round-off (at most 100 passes) instead of OpenSim's 0.5 mm: with exact wraps, the path
/// is then the shortest one for its tangent points, which moment arms by the envelope theorem
/// need.
pub fn wrap_path_converged<D: DualNum<Primitive = f64> + Copy>(
    points: &[V3<D>],
    wraps: &[PathWrap<D>],
) -> WrappedPath<D> {
    run_passes(points, wraps, false, 100, 1e-13)
}

fn run<D: DualNum<Primitive = f64> + Copy>(
    points: &[V3<D>],
    wraps: &[PathWrap<D>],
    stale: bool,
) -> WrappedPath<D> {
    run_passes(points, wraps, stale, 8, 0.0005)
}

fn run_passes<D: DualNum<Primitive = f64> + Copy>(
    points: &[V3<D>],
    wraps: &[PathWrap<D>],
    stale: bool,
    max_passes: usize,
    tolerance: f64,
) -> WrappedPath<D> {
    let mut cur = Current {
        points,
        nodes: (0..points.len()).map(Node::Point).collect(),
        tangents: vec![None; wraps.len()],
        stale: stale.then(|| vec![[None, None]; wraps.len()]),
    };
    let single = wraps.len() == 1;
    let mut order: Vec<usize> = (0..wraps.len()).collect();
    let passes = if wraps.len() < 2 { 1 } else { max_passes };
    let mut last = f64::INFINITY;
    'passes: for pass in 0..passes {
        let mut results = vec![WrapAction::NoWrap; wraps.len()];
        for i in 0..wraps.len() {
            let k = order[i];
            match cur.apply(k, &wraps[k], single) {
                Some(r) => results[i] = r,
                None => break 'passes,
            }
        }
        let length = cur.length().re();
        if (length - last).abs() < tolerance {
            break;
        }
        last = length;
        if pass == 0
            && wraps.len() > 1
            && results[0] == WrapAction::NoWrap
            && results[1] == WrapAction::Inside
        {
            order.swap(0, 1);
            cur.remove(0);
        }
    }
    let length = cur.length();
    let elements = cur
        .nodes
        .iter()
        .filter_map(|n| match *n {
            Node::Point(i) => Some(Element::Point(i)),
            Node::First(k) => Some(Element::Wrap(k)),
            Node::Second(_) => None,
        })
        .collect();
    let final_tangents = cur.stale.is_some().then(|| cur.tangents.clone());
    let mut tangents = cur.tangents.clone();
    for (k, t) in tangents.iter_mut().enumerate() {
        if let Some(t) = t {
            t.r1 = cur.located(Node::First(k));
            t.r2 = cur.located(Node::Second(k));
        }
    }
    WrappedPath {
        length,
        elements,
        tangents,
        final_tangents,
    }
}

/// OpenSim's PathWrap range (1-based indices into the full PathPointSet, values below 1 for
/// the first or last point) as indices into the active points: the first active point at or
/// after the start and the last at or before the end, numbered among the active points
/// (`active[i]` tells whether path point i is active). `None` when no point of the range is
/// active.
pub fn active_range(range: [i32; 2], active: &[bool]) -> Option<(usize, usize)> {
    let n = active.len();
    if n == 0 {
        return None;
    }
    let start = if range[0] < 1 {
        0
    } else {
        range[0] as usize - 1
    };
    let end = if range[1] < 1 {
        n - 1
    } else {
        range[1] as usize - 1
    };
    let end = end.min(n - 1);
    let first = (start..=end).find(|&j| active[j])?;
    let last = (start..=end).rev().find(|&j| active[j])?;
    let index = |j: usize| active[..j].iter().filter(|a| **a).count();
    Some((index(first), index(last)))
}
