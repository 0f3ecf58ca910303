// The domain limits of rapidplan's inputs, in one place: the kernels' own validators
// (kernels/validate.h), the server's wire conversion and the client's checks all enforce these.
// They bound what a checker can hold exactly and how much work one input can ask for; no
// quadcopter planning quantity comes near them. Limits a deployment chooses (obstacles per scene,
// budget caps, pixels per image) are the server's (server/wire.h WireLimits), not these.
#pragma once

namespace rapidplan {

// Every input number: finite, |x| <= kMaxMagnitude. The largest real quantities (a very short
// trajectory's alpha) stay near 1e10; far larger ones overflow inside the kernels (a squared
// 1e200 is inf).
inline constexpr double kMaxMagnitude = 1e12;

// Obstacle coordinates and sizes (m): Embree holds vertices as floats, and the ground truth's
// query slack is relative to the geometry's size.
inline constexpr double kMaxGeometryCoordinate = 1e9;

// The least limits.min_section_time (s): the checks split sections down to it, so their work grows
// like duration / min_section_time.
inline constexpr double kMinSectionTimeFloor = 1e-4;

// Planes, and vertices, of one polytope: building one finds its corners from every triple of
// planes, O(planes^4).
inline constexpr int kMaxPolytopeElements = 64;

// Coefficients of an obstacle's motion polynomial (degree <= 5, ConvexObstacle::motion).
inline constexpr int kMaxMotionCoefficients = 5;

// The longest trajectory (s) a check or a sampler may ask for; the ground truth's work grows with
// the duration.
inline constexpr double kMaxTrajectoryDuration = 60.0;

// The largest ground-truth contact tolerance (m).
inline constexpr double kMaxGroundTruthTolerance = 1.0;

}  // namespace rapidplan
