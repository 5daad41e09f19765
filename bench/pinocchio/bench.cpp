// Pinocchio C++ reference benchmark for the Franka Emika Panda model.
//
// Builds the Panda programmatically (7 revolute-Z joints placed with Craig
// modified-DH fixed transforms RotX(alpha)*TransX(a)*RotZ(theta_offset)*TransZ(d),
// one body per joint with Inertia(mass, com, inertia about the CoM) in the joint
// frame, operational frames "flange" = TransZ(0.107) from joint 7 and
// "tcp" = flange*TransZ(0.1034)), from the text file written by
// bench/pinocchio/export_model.py. Before timing, every golden case in that file
// is recomputed and compared (rnea, crba, nle, gravity, aba, flange/tcp poses,
// tcp Jacobian, tcp classical acceleration); any difference above 1e-9 exits
// with status 2, so the timings are known to be of the golden model.
//
// Usage: bench INPUT.txt [--quick] [--only name,name,...] [--check-only]
// Output: one JSON object on stdout (see print_json); diagnostics on stderr.
//
// Built by bench/pinocchio/build.sh (header-only by default; --lib links the
// wheel's precompiled libpinocchio_default instead).

#include <pinocchio/config.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#ifndef BENCH_FLAGS
#define BENCH_FLAGS "unknown"
#endif
#ifndef BENCH_MODE
#define BENCH_MODE "unknown"
#endif

namespace pin = pinocchio;
constexpr int NV = 7;  // the Panda; checked against the model at run time
using Clock = std::chrono::steady_clock;

// ---------------------------------------------------------------------------
// Keep results alive: the compiler must assume the pointed-to memory is read.
template <class T>
static inline void escape(T const* p) {
  asm volatile("" : : "g"(p) : "memory");
}
static inline void clobber() { asm volatile("" : : : "memory"); }
static volatile double g_sink = 0.0;

// ---------------------------------------------------------------------------
// Input file.
struct JointRow {
  double a, d, alpha, theta, mass, c[3], I[6];  // I: xx xy xz yy yz zz
};

struct Case {
  std::string name;
  Eigen::VectorXd q, qd, qdd, tau_rnea, n, g, qdd_aba0, Jdot_qd_tcp;
  Eigen::MatrixXd M, T_flange, T_tcp, J_tcp;
};

struct Input {
  double gravity[3];
  std::vector<JointRow> joints;
  double flange[4];  // a d alpha theta
  double tcp[3];
  std::vector<Case> cases;
};

[[noreturn]] static void fail(const std::string& msg) {
  std::cerr << "bench: error: " << msg << "\n";
  std::exit(2);
}

struct Reader {
  std::istream& in;
  std::string path;
  void expect(const std::string& kw) {
    std::string tok;
    if (!(in >> tok) || tok != kw) fail(path + ": expected '" + kw + "', got '" + tok + "'");
  }
  double num() {
    std::string tok;
    if (!(in >> tok)) fail(path + ": unexpected end of file");
    char* end = nullptr;
    double v = std::strtod(tok.c_str(), &end);
    if (end == tok.c_str() || *end != '\0') fail(path + ": not a number: '" + tok + "'");
    return v;
  }
  long integer() { return static_cast<long>(num()); }
  Eigen::VectorXd vec(const std::string& kw, int n) {
    expect(kw);
    Eigen::VectorXd v(n);
    for (int i = 0; i < n; ++i) v[i] = num();
    return v;
  }
  Eigen::MatrixXd mat(const std::string& kw, int r, int c) {  // row-major in the file
    expect(kw);
    Eigen::MatrixXd m(r, c);
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < c; ++j) m(i, j) = num();
    return m;
  }
};

static Input read_input(const std::string& path) {
  std::ifstream f(path);
  if (!f) fail("cannot open " + path + " (write it with bench/pinocchio/export_model.py)");
  Reader r{f, path};
  Input in;
  r.expect("tspvc-pinocchio-bench-input");
  if (r.integer() != 1) fail(path + ": unsupported format version");
  r.expect("gravity");
  for (double& v : in.gravity) v = r.num();
  r.expect("njoints");
  const long nj = r.integer();
  if (nj < 1 || nj > 64) fail(path + ": bad njoints");
  for (long i = 0; i < nj; ++i) {
    r.expect("joint");
    if (r.integer() != i + 1) fail(path + ": joints out of order");
    JointRow j;
    j.a = r.num(); j.d = r.num(); j.alpha = r.num(); j.theta = r.num(); j.mass = r.num();
    for (double& v : j.c) v = r.num();
    for (double& v : j.I) v = r.num();
    in.joints.push_back(j);
  }
  r.expect("flange");
  for (double& v : in.flange) v = r.num();
  r.expect("tcp");
  for (double& v : in.tcp) v = r.num();
  r.expect("ncases");
  const long nc = r.integer();
  if (nc < 1) fail(path + ": no cases");
  const int n = static_cast<int>(nj);
  for (long k = 0; k < nc; ++k) {
    r.expect("case");
    if (r.integer() != k) fail(path + ": cases out of order");
    Case c;
    f >> c.name;
    c.q = r.vec("q", n); c.qd = r.vec("qd", n); c.qdd = r.vec("qdd", n);
    c.tau_rnea = r.vec("tau_rnea", n); c.n = r.vec("n", n); c.g = r.vec("g", n);
    c.qdd_aba0 = r.vec("qdd_aba0", n);
    c.M = r.mat("M", n, n);
    c.T_flange = r.mat("T_flange", 4, 4);
    c.T_tcp = r.mat("T_tcp", 4, 4);
    c.J_tcp = r.mat("J_tcp", 6, n);
    c.Jdot_qd_tcp = r.vec("Jdot_qd_tcp", 6);
    in.cases.push_back(std::move(c));
  }
  r.expect("end");
  return in;
}

// ---------------------------------------------------------------------------
// Model: modified DH T_{i-1,i}(q) = RotX(alpha) TransX(a) RotZ(q + theta) TransZ(d)
//                                  = [RotX(alpha) TransX(a) RotZ(theta) TransZ(d)] RotZ(q)
// (RotZ and TransZ commute), so the fixed part is the joint placement and the
// revolute-Z joint supplies RotZ(q).
static pin::SE3 mdh(double a, double d, double alpha, double theta) {
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(alpha, Eigen::Vector3d::UnitX()) *
                             Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitZ()))
                                .toRotationMatrix();
  const Eigen::Vector3d p =
      Eigen::Vector3d(a, 0.0, 0.0) +
      Eigen::AngleAxisd(alpha, Eigen::Vector3d::UnitX()).toRotationMatrix() * Eigen::Vector3d(0.0, 0.0, d);
  return pin::SE3(R, p);
}

struct Built {
  pin::Model model;
  pin::FrameIndex flange = 0, tcp = 0;
};

static Built build_model(const Input& in) {
  Built b;
  pin::Model& model = b.model;
  model.name = "panda";
  pin::JointIndex parent = 0;
  for (size_t i = 0; i < in.joints.size(); ++i) {
    const JointRow& j = in.joints[i];
    const std::string name = "joint" + std::to_string(i + 1);
    parent = model.addJoint(parent, pin::JointModelRZ(), mdh(j.a, j.d, j.alpha, j.theta), name);
    Eigen::Matrix3d I;
    I << j.I[0], j.I[1], j.I[2],
         j.I[1], j.I[3], j.I[4],
         j.I[2], j.I[4], j.I[5];
    model.appendBodyToJoint(parent, pin::Inertia(j.mass, Eigen::Vector3d(j.c[0], j.c[1], j.c[2]), I),
                            pin::SE3::Identity());
  }
  const pin::SE3 flange = mdh(in.flange[0], in.flange[1], in.flange[2], in.flange[3]);
  b.flange = model.addFrame(pin::Frame("flange", parent, 0, flange, pin::OP_FRAME));
  const pin::SE3 tcp_in_flange(Eigen::Matrix3d::Identity(), Eigen::Vector3d(in.tcp[0], in.tcp[1], in.tcp[2]));
  b.tcp = model.addFrame(pin::Frame("tcp", parent, b.flange, flange * tcp_in_flange, pin::OP_FRAME));
  model.gravity = pin::Motion(Eigen::Vector3d(in.gravity[0], in.gravity[1], in.gravity[2]), Eigen::Vector3d::Zero());
  return b;
}

// ---------------------------------------------------------------------------
// Correctness against the golden values.
struct Checker {
  double tol;
  std::map<std::string, double> max_err;
  void cmp(const std::string& what, const Eigen::MatrixXd& got, const Eigen::MatrixXd& want) {
    if (got.rows() != want.rows() || got.cols() != want.cols()) fail(what + ": shape mismatch");
    const double e = (got - want).cwiseAbs().maxCoeff();
    double& m = max_err[what];
    m = std::max(m, std::isfinite(e) ? e : INFINITY);
  }
  bool ok() const {
    for (auto& kv : max_err)
      if (!(kv.second <= tol)) return false;
    return true;
  }
};

static Eigen::MatrixXd symmetrised_upper(const Eigen::MatrixXd& M) {
  Eigen::MatrixXd S = M;
  S.triangularView<Eigen::StrictlyLower>() = S.transpose().triangularView<Eigen::StrictlyLower>();
  return S;
}

static Checker check_golden(const Built& b, const Input& in) {
  Checker ck{1e-9, {}};
  const pin::Model& model = b.model;
  pin::Data data(model);
  const int nv = model.nv;
  for (const Case& c : in.cases) {
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(nv);
    ck.cmp("rnea", pin::rnea(model, data, c.q, c.qd, c.qdd), c.tau_rnea);
    ck.cmp("nonlinear", pin::nonLinearEffects(model, data, c.q, c.qd), c.n);
    ck.cmp("gravity", pin::computeGeneralizedGravity(model, data, c.q), c.g);
    ck.cmp("crba", symmetrised_upper(pin::crba(model, data, c.q)), c.M);
    ck.cmp("crba_world", symmetrised_upper(pin::crba(model, data, c.q, pin::Convention::WORLD)), c.M);
    ck.cmp("aba_zero_torque", pin::aba(model, data, c.q, c.qd, zero), c.qdd_aba0);
    ck.cmp("aba_inverts_rnea", pin::aba(model, data, c.q, c.qd, c.tau_rnea), c.qdd);
    ck.cmp("aba_world_inverts_rnea", pin::aba(model, data, c.q, c.qd, c.tau_rnea, pin::Convention::WORLD), c.qdd);

    pin::forwardKinematics(model, data, c.q);
    pin::updateFramePlacements(model, data);
    ck.cmp("T_flange", data.oMf[b.flange].toHomogeneousMatrix(), c.T_flange);
    ck.cmp("T_tcp", data.oMf[b.tcp].toHomogeneousMatrix(), c.T_tcp);

    pin::Data::Matrix6x J = pin::Data::Matrix6x::Zero(6, nv);
    pin::computeFrameJacobian(model, data, c.q, b.tcp, pin::LOCAL_WORLD_ALIGNED, J);
    ck.cmp("J_tcp", J, c.J_tcp);

    pin::forwardKinematics(model, data, c.q, c.qd, zero);
    const pin::Motion acc = pin::getFrameClassicalAcceleration(model, data, b.tcp, pin::LOCAL_WORLD_ALIGNED);
    ck.cmp("Jdot_qd_tcp", acc.toVector(), c.Jdot_qd_tcp);
  }
  return ck;
}

// ---------------------------------------------------------------------------
// Timing.
struct Timing {
  double median_ns, min_ns, p25_ns, p75_ns;
  long calls_per_batch;
};

// f(k) runs the function once on state k; one "round" = every state once.
// Templated on the callable so the call is inlined into the timing loop.
template <class F>
static Timing time_fn(F&& f, int nstates, bool quick) {
  const double target_batch_s = quick ? 0.004 : 0.020;
  const int nbatches = quick ? 7 : 31;
  const double warmup_s = quick ? 0.02 : 0.2;

  auto run_rounds = [&](long rounds) {
    const auto t0 = Clock::now();
    for (long r = 0; r < rounds; ++r)
      for (int k = 0; k < nstates; ++k) f(k);
    clobber();
    return std::chrono::duration<double>(Clock::now() - t0).count();
  };

  // Warm up (>= warmup_s) while calibrating the rounds per batch to ~target_batch_s.
  long rounds = 1;
  double spent = 0.0;
  for (;;) {
    const double t = run_rounds(rounds);
    spent += t;
    if (t >= target_batch_s / 4 && spent >= warmup_s) {
      rounds = std::max<long>(1, static_cast<long>(rounds * target_batch_s / t));
      break;
    }
    if (t < target_batch_s / 4) rounds *= 2;
  }
  std::vector<double> per_call;
  per_call.reserve(nbatches);
  for (int b = 0; b < nbatches; ++b) {
    const double t = run_rounds(rounds);
    per_call.push_back(t * 1e9 / static_cast<double>(rounds * nstates));
  }
  std::sort(per_call.begin(), per_call.end());
  auto q = [&](double p) { return per_call[static_cast<size_t>(std::lround(p * (per_call.size() - 1)))]; };
  return Timing{q(0.5), per_call.front(), q(0.25), q(0.75), rounds * nstates};
}

static std::string json_escape(const std::string& s) {
  std::string o;
  for (char ch : s) {
    if (ch == '"' || ch == '\\') { o += '\\'; o += ch; }
    else if (static_cast<unsigned char>(ch) < 0x20) { char buf[8]; std::snprintf(buf, sizeof buf, "\\u%04x", ch); o += buf; }
    else o += ch;
  }
  return o;
}

static std::string fmt(double v) {
  char buf[64];
  if (!std::isfinite(v)) return "null";
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

int main(int argc, char** argv) {
  std::string input_path;
  bool quick = false, check_only = false;
  std::vector<std::string> only;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--quick") quick = true;
    else if (a == "--check-only") check_only = true;
    else if (a == "--only" && i + 1 < argc) {
      std::stringstream ss(argv[++i]);
      std::string tok;
      while (std::getline(ss, tok, ',')) if (!tok.empty()) only.push_back(tok);
    } else if (a == "-h" || a == "--help") {
      std::cout << "usage: bench INPUT.txt [--quick] [--only name,...] [--check-only]\n";
      return 0;
    } else if (input_path.empty() && a[0] != '-') input_path = a;
    else fail("unknown argument " + a);
  }
  if (input_path.empty()) fail("no input file (usage: bench INPUT.txt [--quick] [--only a,b] [--check-only])");

  const Input in = read_input(input_path);
  const Built b = build_model(in);
  const pin::Model& model = b.model;
  const int nv = model.nv;
  const int ns = static_cast<int>(in.cases.size());

  const Checker ck = check_golden(b, in);
  for (auto& kv : ck.max_err)
    std::cerr << "bench: check " << kv.first << " max |err| = " << kv.second << "\n";
  if (!ck.ok()) {
    std::cerr << "bench: error: the C++ model does not reproduce the golden values (tol " << ck.tol << ")\n";
    return 2;
  }
  std::cerr << "bench: golden check passed for " << ns << " cases (tol " << ck.tol << ")\n";

  if (nv != NV) fail("bench.cpp is written for a 7-DoF arm, the model has nv = " + std::to_string(nv));

  // States, preallocated outside the timed loops.
  std::vector<Eigen::VectorXd> Q, QD, QDD, TAU;
  for (const Case& c : in.cases) {
    Q.push_back(c.q); QD.push_back(c.qd); QDD.push_back(c.qdd); TAU.push_back(c.tau_rnea);
  }
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(nv);
  pin::Data data(model);
  const pin::FrameIndex tcp = b.tcp;

  Eigen::Matrix<double, 6, NV> J = Eigen::Matrix<double, 6, NV>::Zero();
  Eigen::Matrix<double, 6, 1> jdot_qd;
  Eigen::LLT<Eigen::Matrix<double, NV, NV>, Eigen::Upper> llt_m;  // crba fills the upper triangle only
  Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt_a;                  // of A = J M^-1 J^T
  Eigen::Matrix<double, NV, 6> X;
  Eigen::Matrix<double, 6, 6> A;

  // Controller tick terms: kinematics with velocity (qdd = 0) -> poses and the TCP
  // classical acceleration J_dot*qd; TCP Jacobian; M (crba); n = C qd + g; LLT of M;
  // LLT of the operational-space inverse inertia J M^-1 J^T built with the first LLT.
  auto tick_terms = [&](int k) {
    pin::forwardKinematics(model, data, Q[k], QD[k], zero);
    pin::updateFramePlacements(model, data);
    jdot_qd = pin::getFrameClassicalAcceleration(model, data, tcp, pin::LOCAL_WORLD_ALIGNED).toVector();
    pin::computeFrameJacobian(model, data, Q[k], tcp, pin::LOCAL_WORLD_ALIGNED, J);
    pin::crba(model, data, Q[k]);
    pin::nonLinearEffects(model, data, Q[k], QD[k]);
    llt_m.compute(data.M);                                  // M = U^T U, reads the upper triangle
    X.noalias() = llt_m.matrixL().solve(J.transpose());     // X = U^-T J^T
    A.noalias() = X.transpose() * X;                        // A = J M^-1 J^T
    llt_a.compute(A);
    escape(&data.oMf[tcp]);
    escape(jdot_qd.data());
    escape(data.nle.data());
    escape(&llt_a);
  };

  // Sanity of the tick_terms path (not timed): both LLTs succeed and A = J M^-1 J^T.
  for (int k = 0; k < ns; ++k) {
    tick_terms(k);
    const Eigen::MatrixXd Ms = symmetrised_upper(data.M);
    const Eigen::MatrixXd Jd = J;
    const Eigen::MatrixXd Aref = Jd * Ms.llt().solve(Jd.transpose());
    const double e = (A - Aref).cwiseAbs().maxCoeff();
    if (llt_m.info() != Eigen::Success || llt_a.info() != Eigen::Success || !(e < 1e-9))
      fail("tick_terms self-check failed at case " + std::to_string(k) + " (|A - J M^-1 J^T| = " + fmt(e) + ")");
  }

  if (check_only) {
    std::cout << "{\"pinocchio_version\": \"" << PINOCCHIO_VERSION << "\", \"check_passed\": true}\n";
    return 0;
  }

  std::vector<std::pair<std::string, Timing>> results;
  auto run = [&](const char* name, auto&& f) {
    if (!only.empty() && std::find(only.begin(), only.end(), name) == only.end()) return;
    const Timing t = time_fn(f, ns, quick);
    std::cerr << "bench: " << name << ": " << fmt(t.median_ns) << " ns/call (min " << fmt(t.min_ns)
              << ", " << t.calls_per_batch << " calls/batch)\n";
    results.emplace_back(name, t);
  };

  run("fk", [&](int k) {
    pin::forwardKinematics(model, data, Q[k]);
    pin::updateFramePlacements(model, data);
    escape(&data.oMf[tcp]);
  });
  run("jacobian", [&](int k) {  // includes the forward pass it needs
    pin::computeFrameJacobian(model, data, Q[k], tcp, pin::LOCAL_WORLD_ALIGNED, J);
    escape(J.data());
  });
  run("jdot_qdot", [&](int k) {
    pin::forwardKinematics(model, data, Q[k], QD[k], zero);
    jdot_qd = pin::getFrameClassicalAcceleration(model, data, tcp, pin::LOCAL_WORLD_ALIGNED).toVector();
    escape(jdot_qd.data());
  });
  run("rnea", [&](int k) { escape(pin::rnea(model, data, Q[k], QD[k], QDD[k]).data()); });
  run("nonlinear", [&](int k) { escape(pin::nonLinearEffects(model, data, Q[k], QD[k]).data()); });
  run("gravity", [&](int k) { escape(pin::computeGeneralizedGravity(model, data, Q[k]).data()); });
  run("crba", [&](int k) { escape(pin::crba(model, data, Q[k]).data()); });  // default convention (LOCAL)
  run("crba_world", [&](int k) { escape(pin::crba(model, data, Q[k], pin::Convention::WORLD).data()); });
  run("forward_dynamics", [&](int k) { escape(pin::aba(model, data, Q[k], QD[k], TAU[k]).data()); });
  run("forward_dynamics_world", [&](int k) {
    escape(pin::aba(model, data, Q[k], QD[k], TAU[k], pin::Convention::WORLD).data());
  });
  run("tick_terms", tick_terms);
  g_sink = data.tau[0] + A(0, 0);

  auto obj = [&](auto getter) {
    std::string s = "{";
    for (size_t i = 0; i < results.size(); ++i)
      s += (i ? ", \"" : "\"") + results[i].first + "\": " + fmt(getter(results[i].second));
    return s + "}";
  };

  std::ostringstream o;
  o << "{\"pinocchio_version\": \"" << PINOCCHIO_VERSION << "\"";
  o << ", \"eigen_version\": \"" << EIGEN_WORLD_VERSION << "." << EIGEN_MAJOR_VERSION << "." << EIGEN_MINOR_VERSION << "\"";
  o << ", \"compiler\": \"" << json_escape(std::string("g++ ") + __VERSION__) << "\"";
  o << ", \"flags\": \"" << json_escape(BENCH_FLAGS) << "\"";
  o << ", \"mode\": \"" << json_escape(BENCH_MODE) << "\"";
  o << ", \"model\": {\"nq\": " << model.nq << ", \"nv\": " << nv << ", \"njoints\": " << model.njoints
    << ", \"nframes\": " << model.nframes << "}";
  o << ", \"states\": " << ns;
  o << ", \"method\": \"" << (quick ? "quick: 7 batches of ~4 ms" : "31 batches of ~20 ms after >=0.2 s warm-up")
    << ", cycling through the states; median ns per call\"";
  o << ", \"check\": {\"tolerance\": " << fmt(ck.tol) << ", \"passed\": true, \"max_abs_error\": {";
  {
    bool first = true;
    for (auto& kv : ck.max_err) {
      o << (first ? "" : ", ") << "\"" << kv.first << "\": " << fmt(kv.second);
      first = false;
    }
  }
  o << "}}";
  o << ", \"results_ns\": " << obj([](const Timing& t) { return t.median_ns; });
  o << ", \"results_ns_min\": " << obj([](const Timing& t) { return t.min_ns; });
  o << ", \"results_ns_p25\": " << obj([](const Timing& t) { return t.p25_ns; });
  o << ", \"results_ns_p75\": " << obj([](const Timing& t) { return t.p75_ns; });
  o << "}\n";
  std::cout << o.str();
  return 0;
}
