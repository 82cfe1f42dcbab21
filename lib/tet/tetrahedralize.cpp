// TetGen in library mode (TetGen lives in lib/tet only). Its terminatetetgen() throws an
// int in library mode (TETLIBRARY); every such throw becomes a hand::Error.
#include "hand/tet/tetrahedralize.h"

#include <tetgen.h>

#include <cstdio>
#include <string>
#include <vector>

#include "hand/core/error.h"
#include "hand/core/progress.h"
#include "hand/tet/tet_stats.h"

namespace hand::tet {
namespace {

std::string tetgen_reason(int code) {
  switch (code) {
    case 1: return "out of memory";
    case 2: return "internal error (please report)";
    case 3: return "a self-intersection of the input surfaces";
    case 4: return "a very small input feature size (input points or faces nearly touch)";
    case 5: return "two very close input facets";
    case 10: return "an input error";
    default: return "error " + std::to_string(code);
  }
}

void fill_input(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const Eigen::MatrixXd& holes,
                const Eigen::VectorXd& sizes, tetgenio& in) {
  in.firstnumber = 0;
  in.numberofpoints = static_cast<int>(V.rows());
  in.pointlist = new REAL[3 * V.rows()];
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    for (int k = 0; k < 3; ++k) in.pointlist[3 * i + k] = V(i, k);
  if (sizes.size() == V.rows()) {
    in.numberofpointmtrs = 1;
    in.pointmtrlist = new REAL[V.rows()];
    for (Eigen::Index i = 0; i < V.rows(); ++i) in.pointmtrlist[i] = sizes[i];
  }
  in.numberoffacets = static_cast<int>(F.rows());
  in.facetlist = new tetgenio::facet[F.rows()];
  in.facetmarkerlist = new int[F.rows()];
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    tetgenio::facet& fa = in.facetlist[f];
    tetgenio::init(&fa);
    fa.numberofpolygons = 1;
    fa.polygonlist = new tetgenio::polygon[1];
    tetgenio::init(&fa.polygonlist[0]);
    fa.polygonlist[0].numberofvertices = 3;
    fa.polygonlist[0].vertexlist = new int[3];
    for (int k = 0; k < 3; ++k) fa.polygonlist[0].vertexlist[k] = F(f, k);
    in.facetmarkerlist[f] = 1;
  }
  in.numberofholes = static_cast<int>(holes.rows());
  if (holes.rows() > 0) {
    in.holelist = new REAL[3 * holes.rows()];
    for (Eigen::Index i = 0; i < holes.rows(); ++i)
      for (int k = 0; k < 3; ++k) in.holelist[3 * i + k] = holes(i, k);
  }
}

}  // namespace

TetMesh tetrahedralize(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const Eigen::MatrixXd& holes,
                       const Eigen::VectorXd& sizes, const TetgenOptions& o, TetgenSummary* summary) {
  Timer timer;
  if (V.rows() < 4 || F.rows() < 4) throw Error("tetrahedralize: the surfaces have fewer than 4 faces");
  char buf[160];
  std::snprintf(buf, sizeof buf, "pq%.4g/%.4gQ%s%s", o.radius_edge, o.min_dihedral_deg,
                o.keep_surface ? "Y" : "", sizes.size() == V.rows() ? "m" : "");
  std::string sw = buf;
  if (o.max_volume_mm3 > 0) {
    std::snprintf(buf, sizeof buf, "a%.6g", o.max_volume_mm3);
    sw += buf;
  }
  tetgenio in, out;
  fill_input(V, F, holes, sizes, in);
  std::vector<char> switches(sw.begin(), sw.end());
  switches.push_back('\0');
  try {
    ::tetrahedralize(switches.data(), &in, &out);
  } catch (int code) {
    throw Error("TetGen (" + sw + ") failed: " + tetgen_reason(code));
  }
  if (out.numberoftetrahedra == 0) throw Error("TetGen (" + sw + ") made no tetrahedra");
  TetMesh m;
  m.V.resize(out.numberofpoints, 3);
  for (int i = 0; i < out.numberofpoints; ++i)
    for (int k = 0; k < 3; ++k) m.V(i, k) = out.pointlist[3 * i + k];
  m.T.resize(out.numberoftetrahedra, 4);
  for (int t = 0; t < out.numberoftetrahedra; ++t) {
    for (int k = 0; k < 4; ++k) m.T(t, k) = out.tetrahedronlist[t * out.numberofcorners + k] - out.firstnumber;
    if (signed_volume(m.V.row(m.T(t, 0)), m.V.row(m.T(t, 1)), m.V.row(m.T(t, 2)), m.V.row(m.T(t, 3))) < 0)
      std::swap(m.T(t, 1), m.T(t, 2));
  }
  if (summary) {
    summary->input_vertices = static_cast<int>(V.rows());
    summary->input_faces = static_cast<int>(F.rows());
    summary->holes = static_cast<int>(holes.rows());
    summary->vertices = static_cast<int>(m.V.rows());
    summary->tets = static_cast<int>(m.T.rows());
    summary->switches = sw;
    summary->seconds = timer.seconds();
  }
  return m;
}

}  // namespace hand::tet
