// Same-run peer for `cargo bench -p fovservo --bench step`: ViSP's
// vpServo::computeControlLaw and the classical IBVS law written out in C++,
// for the same points as fovservo's benches. Prints median ns per call.
//
// Planar: the paper's Case 1 rig (two cameras at x = ±δ/2, δ = 1 m, axes
// along +z), world point (0.3, 3.0) m, goal image (−0.1, 0.15), that is the
// point (0.1, 4.0) m. The planar rig's two 1-D images are the x coordinates
// of a point feature in each camera; the plane's motion is (vx, vz).
// 3-D: stereo-basic's rectified pair (δ = 0.2 m), world point
// (0.1, −0.1, 1.5) m, goal image (−0.1, 0.1, 0.05); features (x₁, y) from
// camera 1 and x₂ from camera 2, motion (vx, vy, vz).
//
// Each call starts from the world point: it projects the point into both
// cameras (as fovservo's "step from a world point" does), updates the
// features, and computes the command. vpServo is told the task's degrees of
// freedom through eJe (a 6×2 or 6×3 selection of camera translations; the
// cameras do not rotate relative to the rig), so it solves the same 2×2 or
// 3×3 system as the closed form, through its general interaction-matrix and
// pseudo-inverse path. The closed form is fovservo's classical law
// u = −g Dc⁻¹ (y − y*) for the point's velocity; vpServo returns the camera's
// velocity, which is −u. Both are checked against each other before timing.
//
// Build and run: ./build.sh && ./servo_peer

#include <visp3/core/vpColVector.h>
#include <visp3/core/vpMatrix.h>
#include <visp3/core/vpVelocityTwistMatrix.h>
#include <visp3/visual_features/vpFeaturePoint.h>
#include <visp3/vs/vpServo.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

namespace {

// Compiler barriers: the optimiser may neither assume a value nor drop it.
template <class T> inline void opaque(T &v) { asm volatile("" : "+m"(v) : : "memory"); }
template <class T> inline void keep(const T &v) { asm volatile("" : : "m"(v) : "memory"); }

struct Vec2 { double x, z; };
struct Vec3 { double x, y, z; };

// A call of `law` at `point`, which the optimiser may not assume; the
// result is kept.
template <class P, class F> auto from_point(const P &point, F law) {
  return [&point, law] {
    P p = point;
    opaque(p);
    auto u = law(p);
    keep(u);
    return u;
  };
}

// Median over `batches` of the mean time of `calls` calls of f [ns per call].
template <class F> double median_ns(F f, int calls, int batches) {
  std::vector<double> per_call;
  for (int i = 0; i < calls / 10 + 1; ++i) f();  // warm up
  for (int b = 0; b < batches; ++b) {
    auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < calls; ++i) f();
    auto t1 = std::chrono::steady_clock::now();
    per_call.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / calls);
  }
  std::sort(per_call.begin(), per_call.end());
  return per_call[per_call.size() / 2];
}

// ---- closed form -------------------------------------------------------

// Planar Case 1: y_i = (X ∓ h)/Z, Dc = [[1/Z, −y1/Z], [1/Z, −y2/Z]].
inline Vec2 classical_planar(Vec2 p, double h, const double goal[2], double gain) {
  const double iz = 1.0 / p.z;
  const double y1 = (p.x - h) * iz, y2 = (p.x + h) * iz;
  const double a = iz, b = -y1 * iz, c = iz, d = -y2 * iz;
  const double e1 = y1 - goal[0], e2 = y2 - goal[1];
  const double s = -gain / (a * d - b * c);
  return {s * (d * e1 - b * e2), s * (a * e2 - c * e1)};
}

// Rectified pair: y = ((X − h)/Z, (X + h)/Z, Y/Z); 3×3 Cramer solve.
inline Vec3 classical_stereo(Vec3 p, double h, const double goal[3], double gain) {
  const double iz = 1.0 / p.z;
  const double y1 = (p.x - h) * iz, y2 = (p.x + h) * iz, y3 = p.y * iz;
  const double m[3][3] = {{iz, 0.0, -y1 * iz}, {iz, 0.0, -y2 * iz}, {0.0, iz, -y3 * iz}};
  const double e[3] = {y1 - goal[0], y2 - goal[1], y3 - goal[2]};
  const double c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
  const double c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
  const double c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
  const double det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02;
  const double s = -gain / det;
  // inverse = adjugate / det; u = −g M⁻¹ e
  const double i00 = c00, i01 = m[0][2] * m[2][1] - m[0][1] * m[2][2], i02 = m[0][1] * m[1][2] - m[0][2] * m[1][1];
  const double i10 = c01, i11 = m[0][0] * m[2][2] - m[0][2] * m[2][0], i12 = m[0][2] * m[1][0] - m[0][0] * m[1][2];
  const double i20 = c02, i21 = m[0][1] * m[2][0] - m[0][0] * m[2][1], i22 = m[0][0] * m[1][1] - m[0][1] * m[1][0];
  return {s * (i00 * e[0] + i01 * e[1] + i02 * e[2]), s * (i10 * e[0] + i11 * e[1] + i12 * e[2]),
          s * (i20 * e[0] + i21 * e[1] + i22 * e[2])};
}

// ---- vpServo -----------------------------------------------------------

// A 6×n selection of camera translations (rows 0..2 of the twist).
vpMatrix translations(const unsigned int *axes, unsigned int n) {
  vpMatrix e_j_e(6, n, 0.0);
  for (unsigned int j = 0; j < n; ++j) e_j_e[axes[j]][j] = 1.0;
  return e_j_e;
}

void configure(vpServo &task, const vpMatrix &e_j_e, double gain) {
  task.setServo(vpServo::EYEINHAND_L_cVe_eJe);
  task.setInteractionMatrixType(vpServo::CURRENT, vpServo::PSEUDO_INVERSE);
  task.setLambda(gain);
  task.set_cVe(vpVelocityTwistMatrix());  // identity: cameras fixed in the rig frame
  task.set_eJe(e_j_e);
}

bool close(double a, double b) { return std::fabs(a - b) <= 1e-12 * (1.0 + std::fabs(b)); }

}  // namespace

int main(int argc, char **argv) {
  const int batches = argc > 1 ? std::atoi(argv[1]) : 31;
  const double gain = 1.0;

  // Planar.
  const double h2 = 0.5;
  const double goal2[2] = {-0.1, 0.15};
  const double goal2_z = 1.0 / (goal2[1] - goal2[0]);  // Z* = δ/(y2* − y1*)
  Vec2 p2{0.3, 3.0};

  vpFeaturePoint s1, s2, s1d, s2d;
  s1d.buildFrom(goal2[0], 0.0, goal2_z);
  s2d.buildFrom(goal2[1], 0.0, goal2_z);
  vpServo planar;
  const unsigned int planar_axes[2] = {0, 2};
  configure(planar, translations(planar_axes, 2), gain);
  planar.addFeature(s1, s1d, vpFeaturePoint::selectX());
  planar.addFeature(s2, s2d, vpFeaturePoint::selectX());
  auto visp_planar = [&] {
    Vec2 p = p2;
    opaque(p);
    s1.buildFrom((p.x - h2) / p.z, 0.0, p.z);
    s2.buildFrom((p.x + h2) / p.z, 0.0, p.z);
    vpColVector v = planar.computeControlLaw();
    keep(v[0]);
    return v;
  };

  // 3-D stereo.
  const double h3 = 0.1;
  const double goal3[3] = {-0.1, 0.1, 0.05};
  const double goal3_z = 0.2 / (goal3[1] - goal3[0]);
  Vec3 p3{0.1, -0.1, 1.5};

  vpFeaturePoint t1, t2, t1d, t2d;
  t1d.buildFrom(goal3[0], goal3[2], goal3_z);
  t2d.buildFrom(goal3[1], goal3[2], goal3_z);
  vpServo stereo;
  const unsigned int stereo_axes[3] = {0, 1, 2};
  configure(stereo, translations(stereo_axes, 3), gain);
  stereo.addFeature(t1, t1d, vpFeaturePoint::selectX() | vpFeaturePoint::selectY());  // x₁ and the row y
  stereo.addFeature(t2, t2d, vpFeaturePoint::selectX());
  auto visp_stereo = [&] {
    Vec3 p = p3;
    opaque(p);
    const double iz = 1.0 / p.z;
    t1.buildFrom((p.x - h3) * iz, p.y * iz, p.z);
    t2.buildFrom((p.x + h3) * iz, p.y * iz, p.z);
    vpColVector v = stereo.computeControlLaw();
    keep(v[0]);
    return v;
  };

  // For context: vpServo's default use, one image point and the 6-DOF
  // camera velocity (interaction matrix 2×6, pseudo-inverse by SVD), at
  // camera 1's image of the planar point.
  vpFeaturePoint q1, q1d;
  q1d.buildFrom(goal2[0], 0.0, goal2_z);
  vpServo six;
  six.setServo(vpServo::EYEINHAND_CAMERA);
  six.setInteractionMatrixType(vpServo::CURRENT, vpServo::PSEUDO_INVERSE);
  six.setLambda(gain);
  six.addFeature(q1, q1d);
  auto visp_six = [&] {
    Vec2 p = p2;
    opaque(p);
    q1.buildFrom((p.x - h2) / p.z, 0.0, p.z);
    vpColVector v = six.computeControlLaw();
    keep(v[0]);
    return v;
  };

  auto closed_planar = from_point(p2, [&](Vec2 p) { return classical_planar(p, h2, goal2, gain); });
  auto closed_stereo = from_point(p3, [&](Vec3 p) { return classical_stereo(p, h3, goal3, gain); });

  // The two implementations agree (camera velocity = −point velocity).
  {
    vpColVector v = visp_planar();
    Vec2 u = closed_planar();
    if (!close(-v[0], u.x) || !close(-v[1], u.z)) {
      std::fprintf(stderr, "planar mismatch: vpServo (%g, %g), closed form (%g, %g)\n", -v[0], -v[1], u.x, u.z);
      return 1;
    }
    vpColVector w = visp_stereo();
    Vec3 q = closed_stereo();
    if (!close(-w[0], q.x) || !close(-w[1], q.y) || !close(-w[2], q.z)) {
      std::fprintf(stderr, "stereo mismatch: vpServo (%g, %g, %g), closed form (%g, %g, %g)\n", -w[0], -w[1], -w[2],
                   q.x, q.y, q.z);
      return 1;
    }
    std::printf("point velocity, planar: (%.12g, %.12g); 3-D: (%.12g, %.12g, %.12g)\n", u.x, u.z, q.x, q.y, q.z);
  }

  std::printf("median ns per call over %d batches\n", batches);
  std::printf("vpServo::computeControlLaw, planar (2 features, 2 DOF)  %10.1f\n",
              median_ns(visp_planar, 2000, batches));
  std::printf("vpServo::computeControlLaw, 3-D (3 features, 3 DOF)     %10.1f\n",
              median_ns(visp_stereo, 2000, batches));
  std::printf("vpServo::computeControlLaw, one point, 6-DOF camera     %10.1f\n",
              median_ns(visp_six, 2000, batches));
  std::printf("closed form, planar                                    %10.2f\n",
              median_ns(closed_planar, 2000000, batches));
  std::printf("closed form, 3-D                                       %10.2f\n",
              median_ns(closed_stereo, 2000000, batches));
  return 0;
}
