//! Reference trajectories: a target that moves, q_d(t), q̇_d(t), q̈_d(t).
//!
//! [`PointToPoint`] is the motion of Bestaoui's study (Sec. 6): every joint from q₀ to
//! q_f with |q̇ᵢ| ≤ q̇_max,i and |q̈ᵢ| ≤ q̈_max,i, all arriving together at t_f. The
//! joints move on the straight line of joint space, q_d(t) = q₀ + (q_f − q₀)·s(t),
//! where s rises from 0 to 1 on a trapezoidal velocity profile (a triangle when the
//! cruise speed is not reached) with the normalised limits
//! V = minᵢ q̇_max,i/|Dᵢ| and A = minᵢ q̈_max,i/|Dᵢ|, Dᵢ = q_f,i − q₀,ᵢ: the joint that
//! needs longest sets t_f, and every joint meets its own limits. The paper does not say
//! how its planner [15, 16] synchronises the joints; this is the usual choice.

/// A reference: where the target is, how fast it moves and how it accelerates.
pub trait Reference: Send + Sync {
    /// Number of joints.
    fn dof(&self) -> usize;
    /// (q_d, q̇_d, q̈_d) at time `t`, s (rad, rad/s, rad/s²; m for a prismatic joint).
    fn at(&self, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>);
    /// When the target stops moving (t_f), s; 0 for a constant target.
    fn arrival(&self) -> f64;
}

/// A constant target (regulation): q_d(t) = q_d.
#[derive(Debug, Clone, PartialEq)]
pub struct Constant(pub Vec<f64>);

impl Reference for Constant {
    fn dof(&self) -> usize {
        self.0.len()
    }
    fn at(&self, _t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = self.0.len();
        (self.0.clone(), vec![0.0; n], vec![0.0; n])
    }
    fn arrival(&self) -> f64 {
        0.0
    }
}

/// Synchronised point-to-point motion on a trapezoidal velocity profile (module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct PointToPoint {
    pub q0: Vec<f64>,
    pub qf: Vec<f64>,
    /// Normalised cruise speed V of s(t), 1/s.
    speed: f64,
    /// Normalised acceleration A of s(t), 1/s².
    acceleration: f64,
    /// Acceleration (and deceleration) time, s.
    t_acc: f64,
    /// Arrival time t_f, s.
    t_f: f64,
}

/// Why a motion cannot be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionError {
    #[error("q0 has {q0} joints and qf {qf}: they must match")]
    Length { q0: usize, qf: usize },
    #[error("joint {joint}: {what} must be finite and positive, got {value}")]
    Limit {
        joint: usize,
        what: &'static str,
        value: f64,
    },
    #[error("joint {joint}: positions must be finite")]
    Position { joint: usize },
}

impl PointToPoint {
    /// Plans the motion. `v_max` and `a_max` are per joint (rad/s and rad/s², m/s and
    /// m/s² for a prismatic joint). A motion with q_f = q₀ is at rest (t_f = 0).
    pub fn new(q0: &[f64], qf: &[f64], v_max: &[f64], a_max: &[f64]) -> Result<Self, MotionError> {
        if q0.len() != qf.len() || v_max.len() != q0.len() || a_max.len() != q0.len() {
            return Err(MotionError::Length {
                q0: q0.len(),
                qf: qf.len().min(v_max.len()).min(a_max.len()),
            });
        }
        let mut speed = f64::INFINITY;
        let mut acceleration = f64::INFINITY;
        for i in 0..q0.len() {
            if !(q0[i].is_finite() && qf[i].is_finite()) {
                return Err(MotionError::Position { joint: i });
            }
            for (what, value) in [("v_max", v_max[i]), ("a_max", a_max[i])] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(MotionError::Limit {
                        joint: i,
                        what,
                        value,
                    });
                }
            }
            let d = (qf[i] - q0[i]).abs();
            if d > 0.0 {
                speed = speed.min(v_max[i] / d);
                acceleration = acceleration.min(a_max[i] / d);
            }
        }
        let (t_acc, t_f) = if speed.is_infinite() {
            (0.0, 0.0)
        } else if speed * speed / acceleration >= 1.0 {
            // Triangle: the cruise speed is never reached; peak speed √A.
            let t_acc = (1.0 / acceleration).sqrt();
            speed = acceleration * t_acc;
            (t_acc, 2.0 * t_acc)
        } else {
            let t_acc = speed / acceleration;
            (t_acc, 1.0 / speed + t_acc)
        };
        Ok(Self {
            q0: q0.to_vec(),
            qf: qf.to_vec(),
            speed,
            acceleration,
            t_acc,
            t_f,
        })
    }

    /// A motion that stays at `q`.
    pub fn at_rest(q: &[f64]) -> Self {
        Self {
            q0: q.to_vec(),
            qf: q.to_vec(),
            speed: f64::INFINITY,
            acceleration: f64::INFINITY,
            t_acc: 0.0,
            t_f: 0.0,
        }
    }

    /// s(t), ṡ(t), s̈(t) of the normalised profile.
    fn profile(&self, t: f64) -> (f64, f64, f64) {
        if self.t_f == 0.0 || t >= self.t_f {
            return (1.0, 0.0, 0.0);
        }
        let t = t.max(0.0);
        let (a, v, ta) = (self.acceleration, self.speed, self.t_acc);
        if t < ta {
            (0.5 * a * t * t, a * t, a)
        } else if t <= self.t_f - ta {
            (0.5 * a * ta * ta + v * (t - ta), v, 0.0)
        } else {
            let r = self.t_f - t;
            (1.0 - 0.5 * a * r * r, a * r, -a)
        }
    }
}

impl Reference for PointToPoint {
    fn dof(&self) -> usize {
        self.q0.len()
    }
    fn at(&self, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (s, sd, sdd) = self.profile(t);
        let d: Vec<f64> = self.qf.iter().zip(&self.q0).map(|(f, o)| f - o).collect();
        (
            self.q0.iter().zip(&d).map(|(o, d)| o + d * s).collect(),
            d.iter().map(|d| d * sd).collect(),
            d.iter().map(|d| d * sdd).collect(),
        )
    }
    fn arrival(&self) -> f64 {
        self.t_f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bestaoui Sec. 6: (0, 0, 0) → (1, 1, 0.5), q̇_max = 5, q̈_max = 7.5 on every
    /// joint. The longest joint moves 1 rad; 5²/7.5 > 1, so the profile is a triangle
    /// with t_f = 2√(1/7.5) = 0.7303 s.
    #[test]
    fn the_papers_motion_is_a_triangle_of_0_73_s() {
        let m =
            PointToPoint::new(&[0.0; 3], &[1.0, 1.0, 0.5], &[5.0; 3], &[7.5; 3]).expect("plans");
        assert!((m.arrival() - 2.0 * (1.0f64 / 7.5).sqrt()).abs() < 1e-12);
        let (q, qd, _) = m.at(m.arrival());
        assert_eq!(q, vec![1.0, 1.0, 0.5]);
        assert!(qd.iter().all(|v| *v == 0.0));
    }

    #[test]
    fn every_joint_keeps_its_limits_and_the_profile_is_continuous() {
        let (v, a) = ([2.0, 0.5, 3.0], [4.0, 1.0, 9.0]);
        let m = PointToPoint::new(&[0.0, 1.0, -1.0], &[3.0, 0.5, 2.0], &v, &a).expect("plans");
        let t_f = m.arrival();
        let mut prev = m.at(0.0);
        for k in 1..=20_000 {
            let t = t_f * 1.1 * f64::from(k) / 20_000.0;
            let now = m.at(t);
            for i in 0..3 {
                assert!(now.1[i].abs() <= v[i] * (1.0 + 1e-12), "speed {i} at {t}");
                assert!(
                    now.2[i].abs() <= a[i] * (1.0 + 1e-12),
                    "acceleration {i} at {t}"
                );
                // Position and velocity are continuous (steps of the grid).
                assert!((now.0[i] - prev.0[i]).abs() < 1e-3, "q jumps at {t}");
                assert!((now.1[i] - prev.1[i]).abs() < 1e-2, "q̇ jumps at {t}");
            }
            prev = now;
        }
        // q̇ is the derivative of q (central differences).
        let h = 1e-6;
        for t in [0.1 * t_f, 0.5 * t_f, 0.93 * t_f] {
            let (p, m_) = (m.at(t + h), m.at(t - h));
            let (_, qd, _) = m.at(t);
            for (i, v) in qd.iter().enumerate() {
                assert!(((p.0[i] - m_.0[i]) / (2.0 * h) - v).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn a_motion_to_where_it_is_is_at_rest_and_bad_limits_are_refused() {
        let m = PointToPoint::new(&[0.3], &[0.3], &[1.0], &[1.0]).expect("plans");
        assert_eq!(m.arrival(), 0.0);
        assert_eq!(m.at(0.5).0, vec![0.3]);
        assert!(PointToPoint::new(&[0.0], &[1.0], &[0.0], &[1.0]).is_err());
        assert!(PointToPoint::new(&[0.0], &[f64::NAN], &[1.0], &[1.0]).is_err());
        assert!(PointToPoint::new(&[0.0, 1.0], &[1.0], &[1.0], &[1.0]).is_err());
    }
}
