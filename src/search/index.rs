//! A static k-d tree over canonical primitive start states under the robot's own weighted metric
//! (SO(2) components measured on the circle), for the applicability query of db-A*:
//! all primitives whose start is within a radius of a node's canonical state.
//!
//! Our own rather than kiddo's: it prunes with the exact weighted metric, wrap included, so one
//! query is exact without shifted copies across ±π, and it reports through a callback into the
//! caller's buffer, so a query allocates nothing.

use crate::robot::{MAX_NX, MetricTerm, Robot, so2_distance};

const LEAF_SIZE: usize = 8;

#[derive(Debug, Clone, Copy)]
struct Axis {
    index: usize,
    weight: f64,
    angle: bool,
}

#[derive(Debug, Clone)]
struct Node {
    lo: [f64; MAX_NX],
    hi: [f64; MAX_NX],
    /// Leaf: range in `order`; inner: children indices.
    start: u32,
    end: u32,
    left: u32,
    right: u32,
}

/// Points (canonical states) with ids, indexed for weighted-metric radius queries.
#[derive(Debug, Clone)]
pub struct StateIndex {
    axes: Vec<Axis>,
    points: Vec<[f64; MAX_NX]>,
    order: Vec<u32>,
    nodes: Vec<Node>,
}

impl StateIndex {
    /// Indexes `points` (full states; only the non-translational components are used).
    pub fn new(robot: &dyn Robot, points: impl IntoIterator<Item = [f64; MAX_NX]>) -> StateIndex {
        let axes = robot
            .metric()
            .iter()
            .filter_map(|term| match *term {
                MetricTerm::Position { .. } => None,
                MetricTerm::Angle { index, weight, .. } => Some(Axis {
                    index,
                    weight,
                    angle: true,
                }),
                MetricTerm::Linear { index, weight, .. } => Some(Axis {
                    index,
                    weight,
                    angle: false,
                }),
            })
            .collect();
        let points: Vec<[f64; MAX_NX]> = points.into_iter().collect();
        let mut index = StateIndex {
            axes,
            order: (0..points.len() as u32).collect(),
            points,
            nodes: Vec::new(),
        };
        if !index.points.is_empty() {
            index.build(0, index.points.len());
        }
        index
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when nothing is indexed.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    fn build(&mut self, start: usize, end: usize) -> u32 {
        let (mut lo, mut hi) = ([f64::INFINITY; MAX_NX], [f64::NEG_INFINITY; MAX_NX]);
        for &i in &self.order[start..end] {
            for a in &self.axes {
                let v = self.points[i as usize][a.index];
                lo[a.index] = lo[a.index].min(v);
                hi[a.index] = hi[a.index].max(v);
            }
        }
        let id = self.nodes.len() as u32;
        self.nodes.push(Node {
            lo,
            hi,
            start: start as u32,
            end: end as u32,
            left: 0,
            right: 0,
        });
        if end - start <= LEAF_SIZE || self.axes.is_empty() {
            return id;
        }
        let split = self
            .axes
            .iter()
            .max_by(|a, b| {
                let spread = |x: &Axis| (hi[x.index] - lo[x.index]) * x.weight;
                spread(a).total_cmp(&spread(b))
            })
            .map(|a| a.index)
            .unwrap_or(0);
        let mid = (start + end) / 2;
        let points = &self.points;
        self.order[start..end].select_nth_unstable_by(mid - start, |&a, &b| {
            points[a as usize][split].total_cmp(&points[b as usize][split])
        });
        let left = self.build(start, mid);
        let right = self.build(mid, end);
        let node = &mut self.nodes[id as usize];
        node.left = left;
        node.right = right;
        id
    }

    /// The weighted distance of the non-translational components of `a` and `b`.
    pub fn distance(&self, a: &[f64], b: &[f64]) -> f64 {
        self.axes
            .iter()
            .map(|x| {
                let d = if x.angle {
                    so2_distance(a[x.index], b[x.index])
                } else {
                    (a[x.index] - b[x.index]).abs()
                };
                x.weight * d
            })
            .sum()
    }

    fn lower_bound(&self, node: &Node, q: &[f64]) -> f64 {
        self.axes
            .iter()
            .map(|x| {
                let (v, lo, hi) = (q[x.index], node.lo[x.index], node.hi[x.index]);
                let gap = if v >= lo && v <= hi {
                    0.0
                } else if x.angle {
                    so2_distance(v, lo).min(so2_distance(v, hi))
                } else {
                    (lo - v).max(v - hi)
                };
                x.weight * gap
            })
            .sum()
    }

    /// Calls `found(id)` for every indexed point within `radius` of `q`; returns how many.
    pub fn for_each_within(&self, q: &[f64], radius: f64, mut found: impl FnMut(u32)) -> usize {
        if self.nodes.is_empty() {
            return 0;
        }
        let mut stack = [0u32; 64];
        let mut top = 1;
        let mut count = 0;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            if self.lower_bound(node, q) > radius {
                continue;
            }
            if node.left == 0 {
                for &i in &self.order[node.start as usize..node.end as usize] {
                    if self.distance(&self.points[i as usize], q) <= radius {
                        found(i);
                        count += 1;
                    }
                }
            } else {
                stack[top] = node.left;
                stack[top + 1] = node.right;
                top += 2;
            }
        }
        count
    }
}
