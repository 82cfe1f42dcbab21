#include "anatomy.h"

#include <cmath>
#include <map>
#include <random>

#include "hand/core/error.h"

namespace hand::phantom {
namespace {

constexpr double kPi = 3.14159265358979323846;
double rad(double deg) { return deg * kPi / 180.0; }

// Capsule around the segment a-b with an elliptic section (rx across x, rz across z):
// the point's offset from the segment is scaled per axis, so the sign is exact and the
// value is about a distance near the surface.
double capsule_value(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                     double rx, double rz) {
  Eigen::Vector3d ab = b - a;
  double t = ab.squaredNorm() > 0 ? std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
  Eigen::Vector3d d = p - (a + t * ab);
  double ry = 0.5 * (rx + rz);
  return ellipsoid_value(d, Eigen::Vector3d(rx, ry, rz));
}

Eigen::AlignedBox3d capsule_box(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r) {
  Eigen::AlignedBox3d box(a.cwiseMin(b), a.cwiseMax(b));
  box.min().array() -= r;
  box.max().array() += r;
  return box;
}

// A unit vector tilted from `v` by `deg` degrees in a random direction.
Eigen::Vector3d tilt(const Eigen::Vector3d& v, double deg, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0, 2 * kPi);
  Eigen::Vector3d p = v.unitOrthogonal();
  Eigen::Vector3d q = v.cross(p);
  double phi = u(rng);
  Eigen::Vector3d axis = std::cos(phi) * p + std::sin(phi) * q;
  return (Eigen::AngleAxisd(rad(deg), axis) * v).normalized();
}

// A random vector with a length in [lo, hi].
Eigen::Vector3d random_vector(double lo, double hi, std::mt19937& rng) {
  std::normal_distribution<double> n(0, 1);
  std::uniform_real_distribution<double> u(lo, hi);
  Eigen::Vector3d v(n(rng), n(rng), n(rng));
  return v.normalized() * u(rng);
}

}  // namespace

Eigen::Isometry3d bone_frame(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                             const Eigen::Vector3d& up) {
  Eigen::Vector3d y = dir.normalized();
  Eigen::Vector3d z = (up - up.dot(y) * y).normalized();
  Eigen::Vector3d x = y.cross(z);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = origin;
  return T;
}

double ellipsoid_value(const Eigen::Vector3d& p, const Eigen::Vector3d& r) {
  // Quilez's bound: k0 (k0 - 1) / k1 with k0 = |p / r|, k1 = |p / r²|.
  double k0 = p.cwiseQuotient(r).norm();
  double k1 = p.cwiseQuotient(r.cwiseProduct(r)).norm();
  if (k1 < 1e-12) return -r.minCoeff();
  return k0 * (k0 - 1.0) / k1;
}

double BoneShape::shaft(const Eigen::Vector3d& p) const {
  // A capsule whose axis bows dorsally (a parabola, zero at the base and head centres) and
  // whose section radius varies as tri·cos 3φ, φ from dorsal: a rounded triangle with its
  // apex dorsal and its flat side palmar.
  const double y0 = base_radii.y(), y1 = head_center().y();
  const double t = std::clamp((p.y() - y0) / std::max(y1 - y0, 1e-9), 0.0, 1.0);
  const Eigen::Vector3d d(p.x(), p.y() - (y0 + t * (y1 - y0)), p.z() - 4 * bow * t * (1 - t));
  double v = ellipsoid_value(d, Eigen::Vector3d(shaft_rx, 0.5 * (shaft_rx + shaft_rz), shaft_rz));
  // cos φ from the 3D offset, so that the modulation fades out smoothly over the end caps.
  const double rho = d.norm();
  if (tri != 0 && rho > 1e-9) {
    const double w = d.z() / rho;
    v -= tri * (4 * w * w * w - 3 * w);
  }
  return v;
}

// Trilinear value of an axis-aligned grid; beyond it, the value at the nearest border point
// plus the distance to it (the border lies outside the bone, so the sign stays right).
static double grid_value(const Volume& g, const Eigen::Vector3d& p) {
  Eigen::Vector3d q = (p - g.origin).cwiseQuotient(g.spacing);
  const Eigen::Vector3d hi = (g.dims - Eigen::Vector3i::Ones()).cast<double>();
  const Eigen::Vector3d c = q.cwiseMax(0.0).cwiseMin(hi);
  const double beyond = (q - c).cwiseProduct(g.spacing).norm();
  int i0[3];
  double t[3];
  for (int a = 0; a < 3; ++a) {
    i0[a] = std::min(static_cast<int>(c[a]), std::max(0, g.dims[a] - 2));
    t[a] = c[a] - i0[a];
  }
  double v = 0;
  for (int corner = 0; corner < 8; ++corner) {
    double w = 1;
    int idx[3];
    for (int a = 0; a < 3; ++a) {
      const int bit = (corner >> a) & 1;
      w *= bit ? t[a] : 1 - t[a];
      idx[a] = std::min(i0[a] + bit, g.dims[a] - 1);
    }
    if (w != 0) v += w * g.at(idx[0], idx[1], idx[2]);
  }
  return v + beyond;
}

Eigen::Vector3d BoneShape::midline_point(double y) const {
  if (sdf) {
    if (midline.empty()) return Eigen::Vector3d(0, y, 0);
    const double s = std::clamp(y, 0.0, static_cast<double>(midline.size() - 1));
    const std::size_t i = std::min(static_cast<std::size_t>(s), midline.size() - 1);
    const std::size_t j = std::min(i + 1, midline.size() - 1);
    const Eigen::Vector2d m = midline[i] + (s - i) * (midline[j] - midline[i]);
    return Eigen::Vector3d(m.x(), y, m.y());
  }
  const double y0 = base_radii.y(), y1 = head_center().y();
  const double t = std::clamp((y - y0) / std::max(y1 - y0, 1e-9), 0.0, 1.0);
  return Eigen::Vector3d(0, y, 4 * bow * t * (1 - t));
}

double BoneShape::outer(const Eigen::Vector3d& p) const {
  if (sdf) return grid_value(*sdf, p);
  double f;
  if (carpal) {
    f = ellipsoid_value(p, radii);
  } else {
    double base = ellipsoid_value(p - Eigen::Vector3d(0, base_radii.y(), 0), base_radii);
    double head = tuft_radii.x() > 0 ? ellipsoid_value(p - head_center(), tuft_radii)
                                     : (p - head_center()).norm() - head_radius;
    // Blend widths in mm: the flare from the shaft into the articular ends.
    f = smooth_min(smooth_min(shaft(p), base, 2.5), head, 2.5);
  }
  for (const Blob& b : blobs) {
    double g = ellipsoid_value(p - b.center, b.radii);
    f = b.carve ? -smooth_min(-f, g, b.blend) : smooth_min(f, g, b.blend);
  }
  return f;
}

double BoneShape::cortex(const Eigen::Vector3d& p) const {
  if (carpal) return cortex_end;
  // Thick on the middle of the shaft, thin at the articular ends (smoothstep in between).
  double t = std::clamp(p.y() / std::max(length, 1e-9), 0.0, 1.0);
  double mid = 1.0 - std::abs(2.0 * t - 1.0);  // 0 at the ends, 1 in the middle
  double s = std::clamp((mid - 0.15) / 0.45, 0.0, 1.0);
  s = s * s * (3 - 2 * s);
  return cortex_end + (cortex_shaft - cortex_end) * s;
}

double BoneShape::cancellous(const Eigen::Vector3d& p) const { return outer(p) + cortex(p); }

Eigen::AlignedBox3d BoneShape::local_box() const {
  Eigen::AlignedBox3d box;
  if (sdf) {
    box = mesh_box;
  } else if (carpal) {
    box = Eigen::AlignedBox3d(-radii, radii);
  } else {
    Eigen::Vector3d head = tuft_radii.x() > 0 ? tuft_radii : Eigen::Vector3d::Constant(head_radius);
    double rx = std::max({base_radii.x(), shaft_rx + tri, head.x()});
    double rz = std::max({base_radii.z(), shaft_rz + tri, head.z()});
    box = Eigen::AlignedBox3d(Eigen::Vector3d(-rx, -0.01, -rz),
                              Eigen::Vector3d(rx, length, rz + std::max(bow, 0.0)));
  }
  for (const Blob& b : blobs)
    if (!b.carve) box.extend(Eigen::AlignedBox3d(b.center - b.radii, b.center + b.radii));
  box.min().array() -= 0.5;
  box.max().array() += 0.5;
  return box;
}

Eigen::Vector3d BoneShape::exit_point(const Eigen::Vector3d& from, const Eigen::Vector3d& dir) const {
  double lo = 0, hi = 0.25;
  while (outer(from + hi * dir) < 0 && hi < 100) lo = hi, hi += 0.25;
  for (int i = 0; i < 40; ++i) {
    double mid = 0.5 * (lo + hi);
    (outer(from + mid * dir) < 0 ? lo : hi) = mid;
  }
  return from + lo * dir;
}

double SoftPart::value(const Eigen::Vector3d& p) const {
  if (ellipsoid) return ellipsoid_value(p - center, radii);
  return capsule_value(p, a, b, radii.x(), radii.z());
}

Eigen::AlignedBox3d SoftPart::local_box() const {
  if (ellipsoid) return Eigen::AlignedBox3d(center - radii, center + radii);
  return capsule_box(a, b, std::max(radii.x(), radii.z()));
}

double Tendon::value(const Eigen::Vector3d& p) const { return capsule_value(p, a, b, rx, rz); }

Eigen::AlignedBox3d Tendon::local_box() const { return capsule_box(a, b, std::max(rx, rz)); }

int required_bone(const rig::Skeleton& skeleton, const std::string& name) {
  int i = skeleton.bone_index(name);
  if (i < 0)
    throw Error("skeleton", "hphantom's hand needs bone '" + name + "' (use the default skeleton)");
  return i;
}

void set_long_bone_cortex(BoneShape& b) {
  const bool mc = b.name.rfind("mc", 0) == 0, dist = b.name.rfind("dist", 0) == 0;
  b.cortex_shaft = mc ? 1.4 : dist ? 0.8 : 1.2;
  b.cortex_end = dist ? 0.5 : 0.6;
}

Anatomy build_anatomy(const rig::Skeleton& skeleton) {
  Anatomy A;
  A.skeleton = skeleton;
  A.bones.resize(skeleton.bones.size());
  auto idx = [&](const std::string& name) { return required_bone(skeleton, name); };
  for (std::size_t i = 0; i < skeleton.bones.size(); ++i) A.bones[i].name = skeleton.bones[i].name;

  // Adult lengths (mm): metacarpals after Lazar & Schulter-Ellis (1980, Am J Phys Anthropol
  // 52:143) averages; phalanges after Buryanov & Kotiuk (2010), "Proportions of hand
  // segments", Int J Morphol 28(3):755-758. Shaft half-widths from the same ranges
  // (metacarpal shaft 7-9 mm, proximal phalanx 6-8 mm, distal 4-6 mm wide).
  struct Long {
    const char* name;
    double length, rx, rz;
  };
  const Long longs[] = {
      {"mc1", 46, 4.2, 3.6},   {"mc2", 68, 3.8, 3.4},   {"mc3", 65, 3.8, 3.4},
      {"mc4", 58, 3.2, 3.0},   {"mc5", 53, 3.2, 3.0},   {"prox1", 31, 4.0, 3.0},
      {"dist1", 23, 3.2, 2.2}, {"prox2", 40, 3.8, 2.8}, {"mid2", 23, 3.2, 2.3},
      {"dist2", 17, 2.6, 1.9}, {"prox3", 45, 3.9, 2.9}, {"mid3", 27, 3.4, 2.4},
      {"dist3", 19, 2.7, 2.0}, {"prox4", 42, 3.6, 2.7}, {"mid4", 26, 3.1, 2.3},
      {"dist4", 18, 2.6, 1.9}, {"prox5", 33, 3.2, 2.4}, {"mid5", 18, 2.7, 2.0},
      {"dist5", 16, 2.3, 1.7}};
  for (const auto& l : longs) {
    BoneShape& b = A.bones[idx(l.name)];
    std::string n = l.name;
    bool mc = n.rfind("mc", 0) == 0, dist = n.rfind("dist", 0) == 0;
    b.length = l.length;
    b.shaft_rx = l.rx;
    b.shaft_rz = l.rz;
    // Metacarpal heads are wide and round; phalangeal heads less so; the distal tuft is small.
    b.head_radius = mc ? 1.45 * l.rx : dist ? 1.05 * l.rx : 1.22 * l.rx;
    b.base_radii = mc ? Eigen::Vector3d(n == "mc1" ? 4.6 : (n == "mc2" || n == "mc3") ? 4.0 : 3.6,
                                        4.0, 1.4 * l.rz)
                      : Eigen::Vector3d(1.3 * l.rx, 2.8, 1.35 * l.rz);
    set_long_bone_cortex(b);
    // Asymmetry that registration can lock onto, each feature several voxels and wider than
    // the cortex: shafts palmar-concave (bowed dorsally) with a flat palmar face, bases with
    // palmar tubercles (phalanges; the collateral ligaments' insertions) or a dorsal-radial
    // one (metacarpals; the wrist extensors'), heads with a palmar intercondylar groove, and
    // the distal tufts flattened.
    b.bow = 0.025 * l.length;
    b.tri = (mc ? 0.13 : 0.14) * l.rz;
    const Eigen::Vector3d& br = b.base_radii;
    if (mc) {
      b.blobs.push_back({{-0.4 * br.x(), 1.2 * br.y(), 0.55 * br.z()},
                         {0.45 * br.x(), 0.9 * br.y(), 0.45 * br.z()}, 1.5, false});
    } else {
      for (double side : {-1.0, 1.0})
        b.blobs.push_back({{side * 0.45 * br.x(), 1.1 * br.y(), -0.6 * br.z()},
                           {0.42 * br.x(), 0.8 * br.y(), 0.42 * br.z()}, 1.5, false});
    }
    const double hr = b.head_radius;
    if (dist) {
      b.tuft_radii = Eigen::Vector3d(1.1 * hr, hr, 0.9 * hr);
    } else {
      const Eigen::Vector3d u = Eigen::Vector3d(0, 1, -1).normalized();
      const double a = 0.7 * hr, depth = 0.18 * hr;
      b.blobs.push_back({b.head_center() + (hr + a - depth) * u, {0.35 * hr, a, a}, 1.0, true});
    }
  }
  // Carpals: an ellipsoid with distinct radii and blobs for their characteristic shapes
  // (x ulnar, y distal, z dorsal): the capitate's round proximal head, the hamate's palmar
  // hook, the trapezoid's dorsal wedge, the trapezium's palmar tubercle and distal saddle,
  // the scaphoid's distal tubercle and ulnar concavity, the lunate's distal concavity, the
  // triquetrum's ulnar apex and pisiform facet, the pisiform's distal-palmar lobe.
  struct Carpal {
    const char* name;
    Eigen::Vector3d center, radii;
    std::vector<Blob> blobs;
  };
  const Carpal carpals[] = {
      {"capitate", {-5, -8.5, 0.5}, {3.6, 6.5, 5.2},
       {{{0.3, -3.0, -0.3}, {3.8, 4.2, 4.6}, 2.0, false}, {{0, 5, -6.5}, {3, 3, 3}, 1.5, true}}},
      {"hamate", {9, -7.5, 0}, {6.0, 5.0, 4.6},
       {{{1.5, 1.0, -4.2}, {1.8, 2.4, 2.6}, 1.5, false}}},
      {"trapezoid", {-14.5, -5.5, 0}, {2.8, 4.2, 4.3},
       {{{0.6, 0.8, 1.8}, {3.2, 3.8, 2.6}, 1.5, false}}},
      {"trapezium", {-21.2, -12.5, -5.25}, {5.0, 4.2, 4.6},
       {{{-1.0, 0.5, -3.8}, {2.0, 2.5, 2.0}, 1.5, false},
        {{-1.5, 6.5, 0}, {5.0, 3.0, 2.5}, 1.5, true}}},
      {"scaphoid", {-14.5, -19.5, 0}, {3.6, 5.6, 4.2},
       {{{-0.5, 3.2, -2.8}, {2.2, 2.2, 2.2}, 1.5, false}, {{5.5, 3.5, 0}, {3.5, 3.5, 3.5}, 1.5, true}}},
      {"lunate", {-3, -22.5, 1}, {4.0, 4.6, 5.4}, {{{1.2, 6.0, 1.5}, {4, 4, 4}, 1.5, true}}},
      {"triquetrum", {8, -19.5, 0}, {4.4, 3.4, 4.6},
       {{{3.0, -1.2, 1.2}, {2.6, 2.6, 2.6}, 1.5, false}, {{0.5, 0, -7.5}, {3.5, 3.5, 3.5}, 1.5, true}}},
      {"pisiform", {8.5, -19.5, -10}, {2.4, 3.8, 3.0}, {{{0.8, 1.8, -1.0}, {1.8, 2.0, 1.6}, 1.5, false}}}};
  for (const auto& c : carpals) {
    BoneShape& b = A.bones[idx(c.name)];
    b.carpal = true;
    b.radii = c.radii;
    b.blobs = c.blobs;
    b.cortex_end = 0.6;
    b.to_world = Eigen::Isometry3d::Identity();
    b.to_world.translation() = c.center;
  }

  // Rays: right hand, palm down; x ulnar (thumb at -x), y distal, z dorsal. Metacarpal bases
  // along the distal carpal row, fanning out a few degrees per ray.
  const Eigen::Vector3d up(0, 0, 1);
  struct Ray {
    int finger;
    Eigen::Vector3d base;
    double fan_deg;
  };
  const Ray rays[] = {{2, {-14.5, 0, 0}, -5}, {3, {-5, 0, 1}, 0}, {4, {4.5, -2.2, 0}, 5},
                      {5, {13.5, -2.2, -1.5}, 11}};
  for (const auto& r : rays) {
    Eigen::Vector3d dir(std::sin(rad(r.fan_deg)), std::cos(rad(r.fan_deg)), 0);
    std::string f = std::to_string(r.finger);
    Eigen::Vector3d origin = r.base;
    for (const std::string& n : {"mc" + f, "prox" + f, "mid" + f, "dist" + f}) {
      BoneShape& b = A.bones[idx(n)];
      b.to_world = bone_frame(origin, dir, up);
      origin += (b.length + A.joint_gap) * dir;
    }
  }
  // Thumb: 40° radial of the index ray and 12° palmar, pronated so that its nail faces
  // radially (80° from the fingers' nails, as in a relaxed hand) and its pad the index. Less
  // pronated (43° before), the CMC and MP axes cannot turn the pad to face a fingertip at
  // contact (hrig ik --opposition on the truth rig: 53-89° from facing; now 8-28°). CMC flexion
  // then turns the thumb across the palm and abduction turns it palmar, as in textbooks.
  Eigen::Vector3d tdir =
      Eigen::Vector3d(-std::sin(rad(40)) * std::cos(rad(12)), std::cos(rad(40)) * std::cos(rad(12)),
                      -std::sin(rad(12)))
          .normalized();
  const Eigen::Vector3d tup(-1, 0, 0);
  Eigen::Vector3d torigin(-25, -8, -8);
  for (const char* n : {"mc1", "prox1", "dist1"}) {
    BoneShape& b = A.bones[idx(n)];
    b.to_world = bone_frame(torigin, tdir, tup);
    torigin += (b.length + A.joint_gap) * tdir;
  }

  add_soft_tissue(A);
  return A;
}

void add_soft_tissue(Anatomy& A) {
  auto idx = [&](const std::string& name) { return required_bone(A.skeleton, name); };
  // Soft tissue, each part moving with one bone. Fingers: capsules around the phalanges,
  // shifted palmar for the pulp; palm: capsules around the metacarpals plus a muscular slab
  // (interossei, lumbricals); thenar and hypothenar eminences; a forearm stub at the wrist.
  auto capsule = [&](const std::string& bone, Eigen::Vector3d a, Eigen::Vector3d b, double rx,
                     double rz, bool muscle = false) {
    SoftPart s;
    s.bone = idx(bone);
    s.a = a;
    s.b = b;
    s.radii = Eigen::Vector3d(rx, 0, rz);
    s.muscle = muscle;
    A.soft.push_back(s);
  };
  auto ellipsoid = [&](const std::string& bone, Eigen::Vector3d c, Eigen::Vector3d r,
                       bool muscle) {
    SoftPart s;
    s.bone = idx(bone);
    s.ellipsoid = true;
    s.center = c;
    s.radii = r;
    s.muscle = muscle;
    A.soft.push_back(s);
  };
  for (int f = 1; f <= 5; ++f) {
    std::string s = std::to_string(f);
    double w = f == 5 ? 0.85 : f == 1 ? 1.05 : 1.0;
    const BoneShape& p = A.bones[idx("prox" + s)];
    capsule("prox" + s, {0, 0, -1.0}, {0, p.length, -1.0}, 8.5 * w, 8.0 * w);
    if (f > 1) {
      const BoneShape& m = A.bones[idx("mid" + s)];
      capsule("mid" + s, {0, 0, -1.0}, {0, m.length, -1.0}, 7.6 * w, 7.0 * w);
    }
    const BoneShape& d = A.bones[idx("dist" + s)];
    capsule("dist" + s, {0, 0, -1.2}, {0, d.length - 3.5, -1.5}, 6.9 * w, 6.3 * w);
    const BoneShape& mc = A.bones[idx("mc" + s)];
    capsule("mc" + s, {0, -4, -2.5}, {0, mc.length, -2.5}, 9.0 * w, 9.5 * w);
  }
  ellipsoid("mc3", {-1, 30, -4}, {27, 36, 10}, true);   // palm slab, intrinsic muscles
  ellipsoid("mc1", {3, 16, -4}, {11, 21, 10}, true);    // thenar eminence
  ellipsoid("mc5", {5, 20, -5}, {9, 24, 9}, true);      // hypothenar eminence
  capsule("capitate", {-2, -2, -1}, {-2, -35, -1}, 29, 19, true);  // wrist, forearm stub

  // Tendons close to the bones: flexors palmar, extensors dorsal, each along the base, the
  // shaft and the head of its bone (0.7 mm from the bone's surface).
  for (int f = 1; f <= 5; ++f) {
    std::string s = std::to_string(f);
    std::vector<std::string> seg = {"mc" + s, "prox" + s};
    if (f > 1) seg.push_back("mid" + s);
    for (const auto& n : seg) {
      int bi = idx(n);
      const BoneShape& b = A.bones[bi];
      bool mc = n.rfind("mc", 0) == 0;
      for (int side : {-1, +1}) {
        double r = side < 0 ? (mc || n.rfind("prox", 0) == 0 ? 1.5 : 1.2) : 0.8;
        double rx = side < 0 ? 1.3 * r : 2.2 * r, rz = side < 0 ? 0.9 * r : 0.8 * r;
        double clearance = 0.7 + rz;
        // Through points `clearance` off the bone's surface (which bows) on its midline: at
        // the base, the quarters of the shaft and the head.
        const double y0 = b.base_radii.y(), y1 = b.head_center().y();
        Eigen::Vector3d prev;
        for (int k = 0; k <= 4; ++k) {
          const Eigen::Vector3d inside = b.midline_point(y0 + 0.25 * k * (y1 - y0));
          const Eigen::Vector3d dir(0, 0, side);
          const Eigen::Vector3d q = b.exit_point(inside, dir) + clearance * dir;
          if (k > 0) A.tendons.push_back({bi, prev, q, rx, rz});
          prev = q;
        }
      }
    }
  }
}

void spread_fingers(Anatomy& A, double deg) {
  if (deg == 0) return;
  const std::pair<int, double> turns[] = {{2, 1.0}, {4, -1.0}, {5, -1.6}};
  for (const auto& [finger, k] : turns) {
    const std::string f = std::to_string(finger);
    const BoneShape& mc = A.bones[required_bone(A.skeleton, "mc" + f)];
    const Eigen::Vector3d c = mc.to_world * mc.head_center();
    const Eigen::Isometry3d turn = Eigen::Translation3d(c) *
                                   Eigen::AngleAxisd(rad(k * deg), mc.to_world.linear().col(2).normalized()) *
                                   Eigen::Translation3d(-c);
    for (const std::string& n : {"prox" + f, "mid" + f, "dist" + f}) {
      BoneShape& b = A.bones[required_bone(A.skeleton, n)];
      b.to_world = turn * b.to_world;
    }
  }
}

rig::Rig build_truth_rig(const Anatomy& A, unsigned seed) {
  std::mt19937 rng(seed * 7919u + 17u);
  std::uniform_real_distribution<double> tilt_deg(2.0, 5.0);
  rig::Rig rig;
  rig.model = "full";
  const rig::Skeleton& S = A.skeleton;
  for (const auto& j : S.joints) {
    rig::RigJoint r = rig::rig_joint_of(S, j);
    r.sampled_deg = r.range_deg;
    if (r.dofs == 0) {
      rig.joints.push_back(r);
      continue;
    }
    const BoneShape& parent = A.bones[j.parent];
    const BoneShape& child = A.bones[j.child];
    // Flexion turns the child's long axis palmar: about -x of the child's frame; abduction
    // (radial for fingers) about its dorsal axis. Both tilted off the bone frame.
    Eigen::Matrix3d Rc = child.to_world.linear();
    r.axis_a = tilt(-Rc.col(0), tilt_deg(rng), rng);
    if (r.dofs == 2) {
      Eigen::Vector3d b = tilt(Rc.col(2), tilt_deg(rng), rng);
      r.axis_b = (b - b.dot(r.axis_a) * r.axis_a).normalized();
    }
    // Centre inside the parent's head: the head sphere's centre for long bones, 3.5 mm
    // inside the carpal under the child's base for CMC joints; a few tenths of a mm off.
    Eigen::Vector3d c = parent.carpal
                            ? Eigen::Vector3d(child.to_world * Eigen::Vector3d(0, -A.joint_gap - 3.5, 0))
                            : Eigen::Vector3d(parent.to_world * parent.head_center());
    r.center = c + random_vector(0.05, 0.3, rng);
    // Residuals vanish at the neutral pose and reach 0.2-0.5 mm and 1-2° at the range ends.
    Eigen::VectorXd Q(r.dofs);
    for (int d = 0; d < r.dofs; ++d) Q[d] = std::max(std::abs(r.range_deg(d, 0)), std::abs(r.range_deg(d, 1)));
    for (int k = 0; k < 3; ++k) {
      r.residual_translation[k].c = Eigen::VectorXd::Zero(r.dofs == 1 ? 3 : 6);
      r.residual_rotation[k].c = Eigen::VectorXd::Zero(r.dofs == 1 ? 3 : 6);
    }
    // Per DOF, a linear and a quadratic part orthogonal to each other, so that the residual
    // grows monotonically towards the end of the range where |q| is largest; then the whole
    // residual is scaled so that its largest size over the range is the drawn amplitude.
    std::uniform_real_distribution<double> theta(0.5, 1.05);
    auto fill = [&](rig::Quadratic* comp, double amp_lo, double amp_hi, bool rotation) {
      for (int d = 0; d < r.dofs; ++d) {
        Eigen::Vector3d u = random_vector(1, 1, rng);
        Eigen::Vector3d v = u.unitOrthogonal();
        v = Eigen::AngleAxisd(std::uniform_real_distribution<double>(0, 2 * kPi)(rng), u) * v;
        double th = theta(rng);
        Eigen::Vector3d lin = u * std::cos(th), quad = v * std::sin(th);
        int li = 1 + d, qi = r.dofs == 1 ? 2 : (d == 0 ? 3 : 5);
        for (int k = 0; k < 3; ++k) {
          comp[k].c[li] = lin[k] / Q[d];
          comp[k].c[qi] = quad[k] / (Q[d] * Q[d]);
        }
      }
      // Translation is filled first, while the rotation residual is still zero.
      const rig::ResidualExtent e = rig::residual_extent(r, r.range_deg);
      const double largest = rotation ? e.deg : e.mm;
      double target = std::uniform_real_distribution<double>(amp_lo, amp_hi)(rng);
      for (int k = 0; k < 3; ++k) comp[k].c *= target / largest;
    };
    fill(r.residual_translation, 0.25, 0.45, false);  // mm
    fill(r.residual_rotation, 1.2, 1.8, true);        // degrees
    rig.joints.push_back(r);
  }
  return rig;
}

}  // namespace hand::phantom
