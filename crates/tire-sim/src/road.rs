//! A straight road made of surface segments at road positions.

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::surface::SurfaceKind;

/// Start of the snow section of [`Road::paper_site`], m.
pub const PAPER_SNOW_START_M: f64 = 10.0;
/// Length of the snow section of [`Road::paper_site`] (paper: 5 m), m.
pub const PAPER_SNOW_LENGTH_M: f64 = 5.0;

/// One road segment: `surface` from `start_m` up to the next segment's start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RoadSegment {
    /// Road position where this segment begins, m.
    pub start_m: f64,
    /// Surface of the segment.
    pub surface: SurfaceKind,
}

/// A straight road: segments sorted by start. The first segment also covers every position
/// before its start (the run-up), the last one extends to infinity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Road {
    segments: Vec<RoadSegment>,
}

impl Road {
    /// Builds a road from segments with strictly increasing, finite starts.
    pub fn new(segments: Vec<RoadSegment>) -> Result<Road, SimError> {
        if segments.is_empty() {
            return Err(SimError::InvalidRoad {
                index: 0,
                reason: "a road needs at least one segment",
            });
        }
        for (i, s) in segments.iter().enumerate() {
            if !s.start_m.is_finite() {
                return Err(SimError::InvalidRoad {
                    index: i,
                    reason: "start_m must be finite",
                });
            }
            if i > 0 && s.start_m <= segments[i - 1].start_m {
                return Err(SimError::InvalidRoad {
                    index: i,
                    reason: "segment starts must increase strictly",
                });
            }
        }
        Ok(Road { segments })
    }

    /// One surface everywhere.
    pub fn uniform(surface: SurfaceKind) -> Road {
        Road {
            segments: vec![RoadSegment {
                start_m: 0.0,
                surface,
            }],
        }
    }

    /// The paper's test site (Fig. 3): dry cement run-up, [`PAPER_SNOW_LENGTH_M`] of fresh
    /// snow from [`PAPER_SNOW_START_M`], then dry cement again.
    pub fn paper_site() -> Road {
        Road {
            segments: vec![
                RoadSegment {
                    start_m: 0.0,
                    surface: SurfaceKind::Cement,
                },
                RoadSegment {
                    start_m: PAPER_SNOW_START_M,
                    surface: SurfaceKind::FreshSnow,
                },
                RoadSegment {
                    start_m: PAPER_SNOW_START_M + PAPER_SNOW_LENGTH_M,
                    surface: SurfaceKind::Cement,
                },
            ],
        }
    }

    /// Cement with a fresh-snow patch `patch_m` long every `every_m`, the first at `first_m`,
    /// for every patch that starts before `length_m`: a long run keeps crossing surface
    /// changes instead of settling on one surface. An error unless
    /// `0 < first_m` and `0 < patch_m < every_m`.
    pub fn snow_patches(
        first_m: f64,
        patch_m: f64,
        every_m: f64,
        length_m: f64,
    ) -> Result<Road, SimError> {
        if !(patch_m > 0.0 && every_m > patch_m) {
            return Err(SimError::InvalidRoad {
                index: 1,
                reason: "snow patches need 0 < patch_m < every_m",
            });
        }
        let mut segments = vec![RoadSegment {
            start_m: 0.0,
            surface: SurfaceKind::Cement,
        }];
        let mut at = first_m;
        while at < length_m {
            segments.push(RoadSegment {
                start_m: at,
                surface: SurfaceKind::FreshSnow,
            });
            segments.push(RoadSegment {
                start_m: at + patch_m,
                surface: SurfaceKind::Cement,
            });
            at += every_m;
        }
        Road::new(segments)
    }

    /// The segments, sorted by start.
    pub fn segments(&self) -> &[RoadSegment] {
        &self.segments
    }

    /// Surface at a road position.
    pub fn surface_at(&self, position_m: f64) -> SurfaceKind {
        let i = self
            .segments
            .partition_point(|s| s.start_m <= position_m)
            .saturating_sub(1);
        self.segments[i].surface
    }
}

/// O(1) amortised lookup for positions that never decrease (the vehicle never reverses).
#[derive(Debug, Clone)]
pub(crate) struct RoadCursor {
    index: usize,
}

impl RoadCursor {
    pub(crate) fn new(road: &Road, position_m: f64) -> Self {
        let index = road
            .segments
            .partition_point(|s| s.start_m <= position_m)
            .saturating_sub(1);
        RoadCursor { index }
    }

    #[inline]
    pub(crate) fn surface_at(&mut self, road: &Road, position_m: f64) -> SurfaceKind {
        let segs = &road.segments;
        while self.index + 1 < segs.len() && segs[self.index + 1].start_m <= position_m {
            self.index += 1;
        }
        segs[self.index].surface
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_site_has_five_metres_of_snow() {
        let r = Road::paper_site();
        assert_eq!(r.surface_at(-3.0), SurfaceKind::Cement);
        assert_eq!(r.surface_at(9.999), SurfaceKind::Cement);
        assert_eq!(r.surface_at(10.0), SurfaceKind::FreshSnow);
        assert_eq!(r.surface_at(14.999), SurfaceKind::FreshSnow);
        assert_eq!(r.surface_at(15.0), SurfaceKind::Cement);
    }

    #[test]
    fn cursor_agrees_with_binary_search() {
        let r = Road::paper_site();
        let mut c = RoadCursor::new(&r, 0.0);
        let mut x = 0.0;
        while x < 20.0 {
            assert_eq!(c.surface_at(&r, x), r.surface_at(x));
            x += 0.01;
        }
    }

    #[test]
    fn snow_patches_alternate_and_overlapping_ones_are_rejected() {
        let r = Road::snow_patches(10.0, 5.0, 25.0, 60.0).unwrap();
        let starts: Vec<(f64, SurfaceKind)> = r
            .segments()
            .iter()
            .map(|s| (s.start_m, s.surface))
            .collect();
        use SurfaceKind::{Cement as C, FreshSnow as S};
        assert_eq!(
            starts,
            [(0.0, C), (10.0, S), (15.0, C), (35.0, S), (40.0, C)]
        );
        assert!(Road::snow_patches(10.0, 25.0, 25.0, 60.0).is_err());
        assert!(Road::snow_patches(10.0, 5.0, 0.0, 60.0).is_err());
        assert!(Road::snow_patches(0.0, 5.0, 25.0, 60.0).is_err());
    }

    #[test]
    fn unsorted_segments_are_rejected() {
        let segs = vec![
            RoadSegment {
                start_m: 5.0,
                surface: SurfaceKind::Ice,
            },
            RoadSegment {
                start_m: 1.0,
                surface: SurfaceKind::Cement,
            },
        ];
        assert!(matches!(
            Road::new(segs),
            Err(SimError::InvalidRoad { index: 1, .. })
        ));
    }
}
