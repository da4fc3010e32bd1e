//! A small planar transform tree: the edges heard on /tf_static and /tf, searched
//! breadth-first in either direction. The recording reader finds the LiDAR mounting of a
//! bag with it, and the ROS 2 node (`sextant-ros`) the mounting of a live robot, so both
//! resolve a transform tree the same way.

use crate::ros_msg::Transform3;
use sextant::Pose2;

#[derive(Debug, Clone)]
struct Edge {
    parent: String,
    child: String,
    transform: Transform3,
}

/// The transform edges heard so far, excluding those that touch excluded frames (the odom
/// and map frames, which move and are not part of the robot's body).
#[derive(Debug, Clone, Default)]
pub struct TfTree {
    edges: Vec<Edge>,
}

/// A chain's result: `base_from_frame`, the frames passed, whether the chain flips the
/// scan (an odd number of upside-down transforms).
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// `base_from_frame`.
    pub base_from_frame: Pose2,
    /// The frames from base to the target.
    pub frames: Vec<String>,
    /// True when the chain turns the frame upside down.
    pub mirrored: bool,
}

impl TfTree {
    /// Adds or replaces the edge `parent_from_child` (leading `/` stripped).
    pub fn insert(&mut self, parent: &str, child: &str, transform: Transform3) {
        let (parent, child) = (
            parent.trim_start_matches('/'),
            child.trim_start_matches('/'),
        );
        match self
            .edges
            .iter_mut()
            .find(|e| e.parent == parent && e.child == child)
        {
            Some(e) => e.transform = transform,
            None => self.edges.push(Edge {
                parent: parent.to_string(),
                child: child.to_string(),
                transform,
            }),
        }
    }

    /// True when the edge `parent_from_child` is known (leading `/` stripped).
    pub fn contains(&self, parent: &str, child: &str) -> bool {
        let (parent, child) = (
            parent.trim_start_matches('/'),
            child.trim_start_matches('/'),
        );
        self.edges
            .iter()
            .any(|e| e.parent == parent && e.child == child)
    }

    /// Number of edges.
    pub fn len(&self) -> usize {
        self.edges.len()
    }

    /// True without edges.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// `base_from_target` through the edges (inverted where walked child to parent);
    /// `None` when no chain joins them.
    pub fn chain(&self, base: &str, target: &str) -> Option<Chain> {
        if base == target {
            return Some(Chain {
                base_from_frame: Pose2::IDENTITY,
                frames: vec![base.to_string()],
                mirrored: false,
            });
        }
        let mut seen: Vec<(String, Chain)> = vec![(
            base.to_string(),
            Chain {
                base_from_frame: Pose2::IDENTITY,
                frames: vec![base.to_string()],
                mirrored: false,
            },
        )];
        let mut next = 0;
        while next < seen.len() {
            let (node, here) = seen[next].clone();
            next += 1;
            for e in &self.edges {
                let Some(p) = e.transform.to_pose2() else {
                    continue;
                };
                let (other, step) = if e.parent == node {
                    (&e.child, p)
                } else if e.child == node {
                    (&e.parent, p.inverse())
                } else {
                    continue;
                };
                if seen.iter().any(|(n, _)| n == other) {
                    continue;
                }
                let mut frames = here.frames.clone();
                frames.push(other.clone());
                let chain = Chain {
                    base_from_frame: here.base_from_frame.compose(step),
                    frames,
                    mirrored: here.mirrored ^ e.transform.is_upside_down(),
                };
                if other == target {
                    return Some(chain);
                }
                seen.push((other.clone(), chain));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(p: Pose2) -> Transform3 {
        Transform3::from_pose2(p)
    }

    #[test]
    fn chains_compose_and_invert() {
        let mut tree = TfTree::default();
        tree.insert("base_link", "mount", t(Pose2::new(0.2, 0.0, 0.0)));
        tree.insert("laser", "mount", t(Pose2::new(0.0, 0.1, 0.0)));
        let c = tree.chain("base_link", "laser").unwrap();
        // base_from_laser = base_from_mount * inverse(laser_from_mount).
        assert!((c.base_from_frame.x - 0.2).abs() < 1e-12);
        assert!((c.base_from_frame.y + 0.1).abs() < 1e-12);
        assert_eq!(c.frames, ["base_link", "mount", "laser"]);
        assert!(!c.mirrored);
        assert!(tree.chain("base_link", "camera").is_none());
        assert_eq!(
            tree.chain("x", "x").unwrap().base_from_frame,
            Pose2::IDENTITY
        );
    }

    #[test]
    fn insert_replaces_an_edge() {
        let mut tree = TfTree::default();
        tree.insert("/base_link", "laser", t(Pose2::new(1.0, 0.0, 0.0)));
        tree.insert("base_link", "laser", t(Pose2::new(2.0, 0.0, 0.0)));
        assert_eq!(tree.len(), 1);
        assert!(tree.contains("base_link", "/laser"));
        assert!(!tree.contains("laser", "base_link"));
        assert!((tree.chain("base_link", "laser").unwrap().base_from_frame.x - 2.0).abs() < 1e-12);
    }
}
