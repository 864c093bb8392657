//! The chain a URDF user means (issue #27), when the request names no tip.
//!
//! A chain is the path from the root link to a link; its movable joints are the
//! revolute, continuous and prismatic joints on it (fixed joints are merged). The
//! rule:
//!
//! 1. A path is **admissible** when it has no movable mimic joint, no floating,
//!    planar or other unsupported joint, and no gripper joint. A *gripper joint* is a
//!    movable joint whose name contains `gripper`, `finger`, `knuckle`, `jaw` or
//!    `claw` (any case) and that has a movable non-gripper joint before it (so an
//!    arm whose every joint is a "finger", like ODRI's finger_edu, is still an arm).
//!    The joint's name is what counts, not its child link's: the SO-100's
//!    `wrist_roll` turns a link named `gripper`.
//! 2. The chain ends at its last movable joint. Among the admissible chains the one
//!    with the most revolute (and continuous) joints is taken; ties go to the fewest
//!    prismatic joints (a path that adds one never wins, and a trailing prismatic
//!    joint is never taken), then to the end link whose name sorts first (bytes).
//! 3. The **tip** (where a payload sits, and the task-space PID's point) is the end
//!    link, or, when a link named `tool0` or `flange` (ROS-Industrial's flange frames,
//!    REP 199) hangs from it through fixed joints only, that link (the first by name).
//!    The tip moves nothing itself, so the joints, M, C and g are the same either way.
//!
//! So the Panda's chain is its 7 arm joints (not a finger, which is prismatic), the
//! Z1's its 6 (not `jointGripper`), a UR arm's its 6 ending at `tool0`. A request
//! with `robot.tip` takes any link; every answer names the tip and joints it used,
//! and [`ChainChoice::others`] lists the other chain ends for a message.

use std::collections::HashMap;

/// The words that make a joint a gripper's (rule 1 of the module doc).
const GRIPPER_WORDS: [&str; 5] = ["gripper", "finger", "knuckle", "jaw", "claw"];

/// The flange frames a tip prefers (rule 3).
const FLANGE_NAMES: [&str; 2] = ["tool0", "flange"];

/// The tree of a URDF, by index: links and joints as in the document.
pub struct Tree<'a> {
    pub robot: &'a urdf_rs::Robot,
    pub link_index: HashMap<&'a str, usize>,
    /// The joint whose child each link is (None: the root).
    pub parent_joint: Vec<Option<usize>>,
    /// The joints whose parent each link is.
    pub children: Vec<Vec<usize>>,
    pub root: usize,
}

/// How one joint counts for the rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Fixed,
    Revolute,
    Prismatic,
    /// Movable, but a path through it is not admissible: mimic, floating, planar.
    Barrier,
}

fn role(j: &urdf_rs::Joint) -> Role {
    use urdf_rs::JointType as T;
    match j.joint_type {
        T::Fixed => Role::Fixed,
        _ if j.mimic.is_some() => Role::Barrier,
        T::Revolute | T::Continuous => Role::Revolute,
        T::Prismatic => Role::Prismatic,
        _ => Role::Barrier,
    }
}

fn gripper_named(name: &str) -> bool {
    let lower = name.to_ascii_lowercase();
    GRIPPER_WORDS.iter().any(|w| lower.contains(w))
}

/// A chain end the rule considered: its link and the counts that rank it.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainEnd {
    pub link: usize,
    pub revolute: usize,
    pub prismatic: usize,
}

/// The rule's choice (module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct ChainChoice {
    /// The tip link (rule 3).
    pub tip: usize,
    /// The chain's end link (its last movable joint's child).
    pub end: usize,
    /// Every other admissible chain end, best first.
    pub others: Vec<ChainEnd>,
}

impl Tree<'_> {
    fn child_of(&self, ji: usize) -> usize {
        self.link_index
            .get(self.robot.joints[ji].child.link.as_str())
            .copied()
            .unwrap_or(self.root)
    }

    /// The admissible chain ends with their counts (rule 1–2), in no order; with
    /// `grippers`, the ends through gripper joints too (not those through a mimic,
    /// floating or planar joint, which no chain can have).
    fn ends(&self, grippers: bool) -> Vec<ChainEnd> {
        // Depth-first from the root: (link, revolute, prismatic, any movable
        // non-gripper joint above).
        let mut out = Vec::new();
        let mut stack = vec![(self.root, 0usize, 0usize, false)];
        while let Some((link, rev, pri, arm_above)) = stack.pop() {
            for &ji in &self.children[link] {
                let j = &self.robot.joints[ji];
                let c = self.child_of(ji);
                let r = role(j);
                let gripper = !grippers && r != Role::Fixed && arm_above && gripper_named(&j.name);
                if r == Role::Barrier || gripper {
                    continue;
                }
                let (rev, pri) = match r {
                    Role::Revolute => (rev + 1, pri),
                    Role::Prismatic => (rev, pri + 1),
                    _ => (rev, pri),
                };
                if r != Role::Fixed {
                    out.push(ChainEnd {
                        link: c,
                        revolute: rev,
                        prismatic: pri,
                    });
                }
                let arm = arm_above || (r != Role::Fixed && !gripper_named(&j.name));
                stack.push((c, rev, pri, arm));
            }
        }
        out
    }

    /// The chain the rule takes, or `None` when no admissible chain has a movable
    /// joint.
    pub fn choose(&self) -> Option<ChainChoice> {
        let name = |l: usize| self.robot.links[l].name.as_str();
        let rank = |a: &ChainEnd, b: &ChainEnd| {
            b.revolute
                .cmp(&a.revolute)
                .then(a.prismatic.cmp(&b.prismatic))
                .then_with(|| name(a.link).as_bytes().cmp(name(b.link).as_bytes()))
        };
        let best = self.ends(false).into_iter().min_by(rank)?;
        let tip = self.flange_below(best.link).unwrap_or(best.link);
        // The other ends a user could name: those off the chosen chain (not the
        // links it passes), grippers' included, best first.
        let on_chain = self.path_links(tip);
        let mut others: Vec<ChainEnd> = self
            .ends(true)
            .into_iter()
            .filter(|e| !on_chain.contains(&e.link))
            .collect();
        others.sort_by(rank);
        Some(ChainChoice {
            tip,
            end: best.link,
            others,
        })
    }

    /// The links on the path from the root to `link`, both included.
    fn path_links(&self, mut link: usize) -> Vec<usize> {
        let mut out = vec![link];
        for _ in 0..self.robot.joints.len() {
            let Some(ji) = self.parent_joint[link] else {
                break;
            };
            link = self
                .link_index
                .get(self.robot.joints[ji].parent.link.as_str())
                .copied()
                .unwrap_or(self.root);
            out.push(link);
        }
        out
    }

    /// A link named like a flange (rule 3) hanging from `link` through fixed joints
    /// only, the first by name.
    fn flange_below(&self, link: usize) -> Option<usize> {
        let mut found: Vec<usize> = Vec::new();
        let mut stack = vec![link];
        while let Some(l) = stack.pop() {
            for &ji in &self.children[l] {
                if role(&self.robot.joints[ji]) != Role::Fixed {
                    continue;
                }
                let c = self.child_of(ji);
                if FLANGE_NAMES.contains(&self.robot.links[c].name.as_str()) {
                    found.push(c);
                }
                stack.push(c);
            }
        }
        // By the preference of FLANGE_NAMES (tool0 first), then by name.
        found.into_iter().min_by_key(|l| {
            let name = self.robot.links[*l].name.as_str();
            (FLANGE_NAMES.iter().position(|f| *f == name), name)
        })
    }
}
