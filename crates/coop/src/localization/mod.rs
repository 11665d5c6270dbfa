//! Cooperative localization: robots that see each other (range–bearing or relative position)
//! and a few absolute fixes, fused by a centralised EKF ([`central`]) or by each robot alone
//! with covariance intersection ([`distributed`]); [`scenario`] simulates a team and measures
//! both against dead reckoning (RMSE) and against their own covariance (NEES).

pub mod central;
pub mod distributed;
pub mod model;
pub mod scenario;
