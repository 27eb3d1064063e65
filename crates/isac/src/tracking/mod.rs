//! A moving target, followed across epochs (a foundation: the motion of the world and the
//! filter of the edge server; the epochs of the engine, the EKF, Doppler and the front ends
//! build on them).
//!
//! The world moves the target ([`motion`]): static (the paper), constant velocity with white
//! acceleration, a route of waypoints, or random waypoints, reflected at the area's border. The
//! edge server follows it with a constant-velocity Kalman filter on each epoch's position fix
//! and its covariance ([`filter`]), whose posterior Cramér-Rao bound is the reference line of a
//! track. Times are in seconds, positions in metres, velocities in m/s.

pub mod filter;
pub mod motion;
pub mod session;
pub mod tracker;
