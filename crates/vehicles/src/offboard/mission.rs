//! The plan as MAVLink missions, for autopilots that fly on their own: a waypoint per move,
//! uploaded with the mission protocol (count, the vehicle requests each item, item, ack).

use std::time::{Duration, Instant};

use aeroswarm_plan::Plan;
use mavlink::MavConnection;
use mavlink::common::{self, MavMessage};

use super::dialect::Dialect;
use super::link::{header, open};
use super::{Fleet, OffboardError};
use crate::geodetic::Origin;

/// The plan as mission items: a waypoint at every segment end (global, relative altitude,
/// placed with `origin`), holding for the segment's hold time. A turning segment (a moving
/// hold) is flown through waypoints along its arc (chords within half a metre of it, at most
/// 256 per turn).
pub fn mission_items(
    plan: &Plan,
    d: usize,
    origin: &Origin,
    system: u8,
) -> Vec<common::MISSION_ITEM_INT_DATA> {
    let mut items = Vec::new();
    let segs = &plan.segments[d];
    let mut k = 0;
    while k < segs.len() {
        let q = &segs[k];
        // A move followed by holds at its end: one waypoint with the hold time.
        let mut hold = 0.0;
        let mut j = k + 1;
        while j < segs.len() && segs[j].turn.is_none() && (segs[j].p1 - segs[j].p0).norm() < 1e-9 {
            hold += segs[j].duration_s;
            j += 1;
        }
        let (blends, _) = q.chords(0.5, 256);
        for (i, &s) in blends.iter().enumerate().skip(1) {
            let last = i + 1 == blends.len();
            items.push(waypoint(
                origin,
                if last { q.p1 } else { q.at_blend(s) },
                if last { hold } else { 0.0 },
                items.len(),
                system,
            ));
        }
        k = j;
    }
    items
}

/// One waypoint at `p` (m, ENU), holding `hold` s.
fn waypoint(
    origin: &Origin,
    p: aeroswarm_types::Vec3,
    hold: f64,
    seq: usize,
    system: u8,
) -> common::MISSION_ITEM_INT_DATA {
    let g = origin.to_geodetic(p);
    common::MISSION_ITEM_INT_DATA {
        param1: hold as f32,
        param2: 0.5,
        param3: 0.0,
        param4: f32::NAN,
        x: (g.lat_deg * 1e7).round() as i32,
        y: (g.lon_deg * 1e7).round() as i32,
        z: (g.alt_m - origin.at.alt_m) as f32,
        seq: seq as u16,
        command: common::MavCmd::MAV_CMD_NAV_WAYPOINT,
        target_system: system,
        target_component: 1,
        frame: common::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        current: u8::from(seq == 0),
        autocontinue: 1,
    }
}

/// Uploads every drone's mission with the MAVLink mission protocol (count → the vehicle
/// requests each item → item → … → ack), waiting up to `timeout` for each reply and resending
/// the count or item when it does not come. Returns the items sent per drone.
pub fn upload_mission(
    plan: &Plan,
    fleet: &Fleet,
    origin: &Origin,
    timeout: Duration,
) -> Result<Vec<usize>, OffboardError> {
    let n = plan.segments.len();
    fleet.check(n)?;
    let links = open(&fleet.links)?;
    let mut sent = Vec::with_capacity(n);
    for d in 0..n {
        let v = &fleet.vehicles[d];
        let link = &links[v.link];
        let items = mission_items(plan, d, origin, v.system_id);
        // MISSION_COUNT and each item's seq are uint16 (MAVLink common): no more items fit.
        if items.len() > usize::from(u16::MAX) {
            return Err(OffboardError::Mission {
                drone: d,
                message: format!(
                    "{} mission items, more than a MAVLink mission holds ({})",
                    items.len(),
                    u16::MAX
                ),
            });
        }
        let count = MavMessage::MISSION_COUNT(common::MISSION_COUNT_DATA {
            count: items.len() as u16,
            target_system: v.system_id,
            target_component: 1,
        });
        let fail = |m: String| OffboardError::Mission {
            drone: d,
            message: m,
        };
        let count = Dialect::Common(count);
        let _ = link.send(&header(0), &count);
        let mut last_sent = Instant::now();
        let deadline = Instant::now() + timeout * (items.len() as u32 + 2);
        loop {
            if Instant::now() > deadline {
                return Err(fail("the vehicle stopped answering".into()));
            }
            match link.try_recv() {
                Ok((h, Dialect::Common(msg))) if h.system_id == v.system_id => match msg {
                    MavMessage::MISSION_REQUEST_INT(r) => {
                        let item = items.get(r.seq as usize).ok_or_else(|| {
                            fail(format!("asked for item {} of {}", r.seq, items.len()))
                        })?;
                        let _ = link.send(
                            &header(0),
                            &Dialect::Common(MavMessage::MISSION_ITEM_INT(item.clone())),
                        );
                        last_sent = Instant::now();
                    }
                    // pymavlink and older firmware still ask with the deprecated request.
                    #[allow(deprecated)]
                    MavMessage::MISSION_REQUEST(r) => {
                        let item = items.get(r.seq as usize).ok_or_else(|| {
                            fail(format!("asked for item {} of {}", r.seq, items.len()))
                        })?;
                        let _ = link.send(
                            &header(0),
                            &Dialect::Common(MavMessage::MISSION_ITEM_INT(item.clone())),
                        );
                        last_sent = Instant::now();
                    }
                    MavMessage::MISSION_ACK(a) => {
                        if a.mavtype == common::MavMissionResult::MAV_MISSION_ACCEPTED {
                            break;
                        }
                        return Err(fail(format!("rejected: {:?}", a.mavtype)));
                    }
                    _ => {}
                },
                Ok(_) => {}
                Err(_) => {
                    if last_sent.elapsed() > timeout {
                        let _ = link.send(&header(0), &count);
                        last_sent = Instant::now();
                    }
                    std::thread::sleep(Duration::from_millis(2));
                }
            }
        }
        sent.push(items.len());
    }
    Ok(sent)
}
