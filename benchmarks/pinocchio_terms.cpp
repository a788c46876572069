/*
 * The IFPC model terms computed with Pinocchio (C++), the way a Pinocchio user would, beside the
 * generated `<prefix>_terms` linked into the same program: cross-check, timing, instruction counts.
 * Build and drive it with benchmarks/pinbench.py (speed_table.py, scaling.py); verify/reference.py
 * is the recipe, in Python.
 *
 * The model is the free-flyer Pinocchio model of the robot, locked joints removed
 * (buildReducedModel), with the support frame S added and gravity -g0 e_z, as dumped by
 * pinbench.py with `Model.saveToBinary`. Per call:
 *   1. computeJointJacobians at the joint angles with the free flyer at identity: the LOCAL
 *      Jacobian of S, Js = [J_b J_theta] (independent of the base placement), gives
 *      N = [-J_b^-1 J_theta ; I]; the placement of S re-places the free flyer so that S is the
 *      world (every world quantity is then expressed in S);
 *   2. v = N dtheta; computeJointJacobiansTimeVariation(q, v): the support drift dJs v gives
 *      a0 = [-J_b^-1 dJs v ; 0]; WORLD frame Jacobians and their time variations of B and of each
 *      extremity give the extremity pose, Jacobian and classical acceleration relative to B; the
 *      LOCAL_WORLD_ALIGNED Jacobian of B gives the base Jacobian;
 *   3. computeCentroidalMapTimeVariation(q, v): Ag, dAg and the CoM; transported to the support
 *      point, D21 = X Ag N, h_S = X Ag v, vC2 = X (Ag a0 + dAg v); g2 from the CoM;
 *   4. torque terms (skipped in "angle" mode): crba, nonLinearEffects and
 *      computeGeneralizedGravity, projected with N: D11 = N^T M N, vC1 = N^T (M a0 + nle - g),
 *      g1 = N^T g (with N's identity block exploited, as a careful user would).
 * Algorithms run from libpinocchio_default.so (explicit instantiations, Eigen::Ref arguments).
 *
 * The generated `<prefix>_terms_angle` (what an angle-mode tick reads, into the same struct) is linked too,
 * as ifpc_bench_terms_angle: timed and counted beside Pinocchio's angle-mode terms ("ifpc_angle").
 *
 * Usage: pinocchio_terms MODEL.bin SPEC.txt STATES.txt check
 *        pinocchio_terms MODEL.bin SPEC.txt STATES.txt time REPS [BLOCK]
 *        pinocchio_terms MODEL.bin SPEC.txt STATES.txt count full|angle|ifpc|ifpc_angle CALLS
 */
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/centroidal.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics-derivatives.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace pin = pinocchio;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using CRef = Eigen::Ref<const VectorXd>;
using Matrix6x = pin::Data::Matrix6x;

/* The generated <prefix>_terms, bound to this name at link time (-Wl,--defsym). */
extern "C" int ifpc_bench_terms(const double *theta, const double *dtheta, double *out);
/* The generated <prefix>_terms_angle (the same struct, the fields an angle-mode tick reads), bound the same way. */
extern "C" int ifpc_bench_terms_angle(const double *theta, const double *dtheta, double *out);

struct Field {
    long offset = -1, size = 0;
};

/* SPEC.txt (written by pinbench.py): one "key values..." line each. */
struct Spec {
    int nj = 0, nt = 0, size = 0;
    std::vector<int> rows, q_index, q_size, v_index, ext;
    int support = -1, base = -1;
    std::map<std::string, Field> fields;

    explicit Spec(const char *path)
    {
        std::ifstream in(path);
        std::string line;
        while (std::getline(in, line)) {
            std::istringstream s(line);
            std::string key;
            s >> key;
            auto ints = [&s]() { std::vector<int> v; int x; while (s >> x) v.push_back(x); return v; };
            if (key == "nj") s >> nj;
            else if (key == "nt") s >> nt;
            else if (key == "size") s >> size;
            else if (key == "rows") rows = ints();
            else if (key == "q_index") q_index = ints();
            else if (key == "q_size") q_size = ints();
            else if (key == "v_index") v_index = ints();
            else if (key == "support") s >> support;
            else if (key == "base") s >> base;
            else if (key == "ext") ext = ints();
            else if (key == "field") { std::string name; Field f; s >> name >> f.offset >> f.size; fields[name] = f; }
        }
        if (nj <= 0 || (int)rows.size() != nt || (int)q_index.size() != nj || (int)v_index.size() != nj || support < 0
            || base < 0 || size <= 0) {
            std::fprintf(stderr, "%s: incomplete spec\n", path);
            std::exit(1);
        }
    }
};

static Eigen::Matrix3d skew(const Eigen::Vector3d &p)
{
    Eigen::Matrix3d s;
    s << 0.0, -p[2], p[1], p[2], 0.0, -p[0], -p[1], p[0], 0.0;
    return s;
}

class PinocchioTerms {
public:
    PinocchioTerms(const char *model_path, const Spec &spec) : spec_(spec)
    {
        model_.loadFromBinary(model_path);
        data_ = pin::Data(model_);
        const int nv = model_.nv, nj = spec.nj;
        q0_ = pin::neutral(model_);
        q_ = q0_;
        v_ = VectorXd::Zero(nv);
        a0_ = VectorXd::Zero(nv);
        tau0_ = VectorXd::Zero(nv);
        mass_ = pin::computeTotalMass(model_);
        g0_ = -model_.gravity.linear()[2];
        order_.resize(6 + nj);  // [free flyer ; theta] in model v indices
        for (int i = 0; i < 6; ++i) order_[i] = i;
        for (int i = 0; i < nj; ++i) order_[6 + i] = spec.v_index[i];
        for (Matrix6x *m : {&Js_, &dJs_, &Jb_, &dJb_, &Jb_lwa_, &Je_, &dJe_, &Jd_}) *m = Matrix6x::Zero(6, nv);
        for (Matrix6x *m : {&Jt_, &Nb_, &Jrel_, &P6_, &W_}) *m = Matrix6x::Zero(6, nj);
        Mo_ = MatrixXd::Zero(6 + nj, 6 + nj);
        T_ = MatrixXd::Zero(nj, nj);
        f_com_ = field("com"), f_mom_ = field("momentum"), f_d21_ = field("d21"), f_vc2_ = field("vc2");
        f_g2_ = field("g2"), f_mass_ = field("mass_matrix"), f_bias_ = field("bias"), f_grav_ = field("gravity");
        f_bpose_ = field("base_pose"), f_bjac_ = field("base_jac"), f_epose_ = field("ext_pose");
        f_ejac_ = field("ext_jac"), f_eacc_ = field("ext_jdot_dtheta");
    }

    /* Every term into out (the <prefix>_terms_t layout); torque = false skips D11, vC1, g1. */
    void compute(const double *theta, const double *dtheta, double *out, bool torque)
    {
        const Spec &sp = spec_;
        const int nj = sp.nj;
        const Eigen::Map<const VectorXd> dth(dtheta, nj);

        // 1. joints, free flyer at identity: N from the LOCAL Jacobian of S, then re-place the base
        q_ = q0_;
        for (int i = 0; i < nj; ++i) {
            if (sp.q_size[i] == 2) {
                q_[sp.q_index[i]] = std::cos(theta[i]);
                q_[sp.q_index[i] + 1] = std::sin(theta[i]);
            } else {
                q_[sp.q_index[i]] = theta[i];
            }
        }
        pin::computeJointJacobians(model_, data_, CRef(q_));
        const pin::SE3 oMs0 = pin::updateFramePlacement(model_, data_, sp.support);
        Js_.setZero();
        pin::getFrameJacobian(model_, data_, sp.support, pin::LOCAL, Js_);
        lu_.compute(Js_.leftCols<6>());
        Jt_ = Js_(Eigen::all, sp.v_index);
        Nb_ = lu_.solve(Jt_);
        Nb_ *= -1.0;  // N = [Nb ; I] in [free flyer ; theta] order
        const pin::SE3 &P = model_.jointPlacements[1];
        const pin::SE3 M = P.actInv(oMs0.actInv(P));  // P^-1 oMs0^-1 P puts S at the origin
        q_.head<3>() = M.translation();
        q_.segment<4>(3) = Eigen::Quaterniond(M.rotation()).coeffs();

        // 2. velocity, support drift, base and extremities
        v_.head<6>().noalias() = Nb_ * dth;
        v_(sp.v_index) = dth;
        pin::computeJointJacobiansTimeVariation(model_, data_, CRef(q_), CRef(v_));
        dJs_.setZero();
        pin::getFrameJacobianTimeVariation(model_, data_, sp.support, pin::LOCAL, dJs_);
        a0_.head<6>() = -lu_.solve(dJs_ * v_);  // a0 = [-J_b^-1 dJs v ; 0]

        const pin::SE3 oMb = pin::updateFramePlacement(model_, data_, sp.base);
        Jb_.setZero();
        dJb_.setZero();
        Jb_lwa_.setZero();
        pin::getFrameJacobian(model_, data_, sp.base, pin::WORLD, Jb_);
        pin::getFrameJacobianTimeVariation(model_, data_, sp.base, pin::WORLD, dJb_);
        pin::getFrameJacobian(model_, data_, sp.base, pin::LOCAL_WORLD_ALIGNED, Jb_lwa_);
        put(out, f_bpose_, 0, oMb.toHomogeneousMatrix());
        project(Jb_lwa_, P6_);
        put_rows(out, f_bjac_, 0, P6_);
        const pin::SE3::ActionMatrixType Ad = oMb.inverse().toActionMatrix();  // world spatial -> B spatial
        const pin::Motion vb(Jb_ * v_), ab(Jb_.leftCols<6>() * a0_.head<6>() + dJb_ * v_);
        for (size_t e = 0; e < sp.ext.size(); ++e) {
            Je_.setZero();
            dJe_.setZero();
            pin::getFrameJacobian(model_, data_, sp.ext[e], pin::WORLD, Je_);
            pin::getFrameJacobianTimeVariation(model_, data_, sp.ext[e], pin::WORLD, dJe_);
            const pin::SE3 bMe = oMb.actInv(pin::updateFramePlacement(model_, data_, sp.ext[e]));
            const Eigen::Vector3d p = bMe.translation();
            // twist of e relative to B, in B, at B's origin (zero off the chain B -> e), then at e's origin
            Jd_ = Je_ - Jb_;
            Jrel_.noalias() = Ad * Jd_(Eigen::all, sp.v_index);
            Jrel_.topRows<3>() -= skew(p) * Jrel_.bottomRows<3>();
            const pin::Motion ve(Je_ * v_), ae(Je_.leftCols<6>() * a0_.head<6>() + dJe_ * v_), vrel_w = ve - vb;
            const pin::Motion::Vector6 A = Ad * (ae - ab - vb.cross(vrel_w)).toVector();
            const pin::Motion::Vector6 V = Ad * vrel_w.toVector();
            const Eigen::Vector3d vO = V.head<3>(), w = V.tail<3>(), aO = A.head<3>(), dw = A.tail<3>();
            pin::Motion::Vector6 acc;
            acc << aO + dw.cross(p) + w.cross(vO + w.cross(p)), dw;
            put(out, f_epose_, e, bMe.toHomogeneousMatrix());
            put_rows(out, f_ejac_, e, Jrel_);
            put_rows(out, f_eacc_, e, acc);
        }

        // 3. centroidal map and its time variation, transported from the CoM to the support point
        pin::computeCentroidalMapTimeVariation(model_, data_, CRef(q_), CRef(v_));
        const Eigen::Vector3d r = data_.com[0];
        Eigen::Matrix<double, 6, 6> X = Eigen::Matrix<double, 6, 6>::Identity();
        X.bottomLeftCorner<3, 3>() = skew(r);
        project(data_.Ag, W_);
        P6_.noalias() = X * W_;  // D21 = X Ag N
        const pin::Motion::Vector6 h = X * (data_.Ag * v_);
        const pin::Motion::Vector6 dh = X * (data_.Ag.leftCols<6>() * a0_.head<6>() + data_.dAg * v_);
        const Eigen::Vector3d f(0.0, 0.0, mass_ * g0_);
        pin::Motion::Vector6 g2;
        g2 << f, r.cross(f);
        put(out, f_com_, 0, r);
        put_rows(out, f_mom_, 0, h);
        put_rows(out, f_d21_, 0, P6_);
        put_rows(out, f_vc2_, 0, dh);
        put_rows(out, f_g2_, 0, g2);
        if (!torque)
            return;

        // 4. joint-space terms: CRBA and the nonlinear effects, projected with N = [Nb ; I]:
        //    N^T M N = Mtt + Nb^T W + W^T Nb with W = Mbt + Mbb Nb / 2 (Mbb symmetric)
        pin::crba(model_, data_, CRef(q_));
        data_.M.triangularView<Eigen::StrictlyLower>() = data_.M.transpose().triangularView<Eigen::StrictlyLower>();
        pin::nonLinearEffects(model_, data_, CRef(q_), CRef(v_));
        pin::computeGeneralizedGravity(model_, data_, CRef(q_));
        Mo_ = data_.M(order_, order_);  // [free flyer ; theta] order
        W_ = Mo_.topRightCorner(6, nj);
        W_.noalias() += 0.5 * Mo_.topLeftCorner<6, 6>() * Nb_;
        T_.noalias() = Nb_.transpose().lazyProduct(W_);
        map(out, f_mass_, 0, nj, nj) = Mo_.bottomRightCorner(nj, nj) + T_ + T_.transpose();
        tau0_.noalias() = data_.M.leftCols<6>() * a0_.head<6>();  // M a0 + nle - g (a0 is zero past the free flyer)
        tau0_ += data_.nle - data_.g;
        map(out, f_bias_, 0, nj, 1) = Nb_.transpose() * tau0_.head<6>() + tau0_(sp.v_index);
        map(out, f_grav_, 0, nj, 1) = Nb_.transpose() * data_.g.head<6>() + data_.g(sp.v_index);
    }

private:
    using RowMap = Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

    /* out = J N for a 6 x nv matrix J (columns in model v order). */
    void project(const Matrix6x &J, Matrix6x &out) const
    {
        out = J(Eigen::all, spec_.v_index);
        out.noalias() += J.leftCols<6>() * Nb_;
    }

    /* Block `block` of a field as a rows x cols row-major matrix (a scratch buffer if the folder has no such field). */
    RowMap map(double *out, const Field *f, size_t block, long rows, long cols)
    {
        const long n = rows * cols;
        if (f->offset < 0 || (long)(block + 1) * n > f->size) {
            scratch_.resize(n);
            return RowMap(scratch_.data(), rows, cols);
        }
        return RowMap(out + f->offset + block * n, rows, cols);
    }

    template <typename Mat> void put(double *out, const Field *f, size_t block, const Mat &m)
    {
        map(out, f, block, m.rows(), m.cols()) = m;
    }

    /* The rows of a 6-row matrix that the model keeps (all, or x z pitch in the plane). */
    template <typename Mat> void put_rows(double *out, const Field *f, size_t block, const Mat &m)
    {
        if (spec_.nt == 6)
            map(out, f, block, 6, m.cols()) = m;
        else
            map(out, f, block, spec_.nt, m.cols()) = m(spec_.rows, Eigen::all);
    }

    const Field *field(const char *name) const
    {
        auto it = spec_.fields.find(name);
        return it == spec_.fields.end() ? &none_ : &it->second;
    }

    const Spec &spec_;
    const Field none_;
    const Field *f_com_, *f_mom_, *f_d21_, *f_vc2_, *f_g2_, *f_mass_, *f_bias_, *f_grav_, *f_bpose_, *f_bjac_, *f_epose_,
        *f_ejac_, *f_eacc_;
    pin::Model model_;
    pin::Data data_;
    VectorXd q0_, q_, v_, a0_, tau0_;
    double mass_ = 0.0, g0_ = 0.0;
    std::vector<int> order_;
    std::vector<double> scratch_;
    Matrix6x Js_, dJs_, Jb_, dJb_, Jb_lwa_, Je_, dJe_, Jd_;  // 6 x nv
    Matrix6x Jt_, Nb_, Jrel_, P6_, W_;                        // 6 x nj
    Eigen::PartialPivLU<Eigen::Matrix<double, 6, 6>> lu_;
    MatrixXd Mo_, T_;
};

static PinocchioTerms *g_pin;

/* The kernels, not inlined so that callgrind can count each one (--toggle-collect). */
extern "C" __attribute__((noinline)) void bench_pinocchio_terms(const double *th, const double *dth, double *out)
{
    g_pin->compute(th, dth, out, true);
}

extern "C" __attribute__((noinline)) void bench_pinocchio_angle(const double *th, const double *dth, double *out)
{
    g_pin->compute(th, dth, out, false);
}

extern "C" __attribute__((noinline)) void bench_ifpc_terms(const double *th, const double *dth, double *out)
{
    ifpc_bench_terms(th, dth, out);
}

extern "C" __attribute__((noinline)) void bench_ifpc_angle(const double *th, const double *dth, double *out)
{
    ifpc_bench_terms_angle(th, dth, out);
}

typedef void (*Kernel)(const double *, const double *, double *);

static double now()
{
    timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(int argc, char **argv)
{
    if (argc < 5) {
        std::fprintf(stderr, "usage: %s MODEL.bin SPEC.txt STATES.txt check|time REPS [BLOCK]|count KERNEL CALLS\n", argv[0]);
        return 1;
    }
    const Spec spec(argv[2]);
    PinocchioTerms pt(argv[1], spec);
    g_pin = &pt;
    const int nj = spec.nj;
    std::vector<std::vector<double>> states;  // theta then dtheta
    {
        std::ifstream in(argv[3]);
        std::vector<double> s(2 * nj);
        while (true) {
            for (double &x : s)
                in >> x;
            if (!in)
                break;
            states.push_back(s);
        }
    }
    if (states.empty()) {
        std::fprintf(stderr, "%s: no states\n", argv[3]);
        return 1;
    }
    const size_t ns = states.size();
    std::vector<double> out_pin(spec.size), out_ifpc(spec.size);
    const std::string mode = argv[4];

    if (mode == "check") {  // every field, every state: worst |pin - ifpc| / max |ifpc|
        std::map<std::string, std::pair<double, double>> worst;  // field -> (max |diff|, max |ifpc|)
        for (const auto &s : states) {
            std::fill(out_pin.begin(), out_pin.end(), NAN);
            bench_pinocchio_terms(s.data(), s.data() + nj, out_pin.data());
            bench_ifpc_terms(s.data(), s.data() + nj, out_ifpc.data());
            for (const auto &[name, f] : spec.fields) {
                auto &w = worst[name];
                for (long k = f.offset; k < f.offset + f.size; ++k) {
                    const double d = std::fabs(out_pin[k] - out_ifpc[k]);
                    w.first = std::isnan(d) ? INFINITY : std::max(w.first, d);
                    w.second = std::max(w.second, std::fabs(out_ifpc[k]));
                }
            }
        }
        double rel_max = 0.0;
        for (const auto &[name, w] : worst) {
            const double rel = w.first / std::max(w.second, 1e-300);
            rel_max = std::max(rel_max, rel);
            std::printf("field %s abs %.3e rel %.3e\n", name.c_str(), w.first, rel);
        }
        std::printf("check states %zu rel_max %.3e\n", ns, rel_max);
        return rel_max <= 1e-9 ? 0 : 3;
    }

    if (mode == "time") {  // rounds of BLOCK calls of each kernel in turn; one sample per call
        const long reps = argc > 5 ? std::atol(argv[5]) : 10000, block = argc > 6 ? std::atol(argv[6]) : 100;
        const char *names[] = {"pinocchio_terms", "ifpc_terms", "pinocchio_angle", "ifpc_angle"};
        const Kernel kernels[] = {bench_pinocchio_terms, bench_ifpc_terms, bench_pinocchio_angle, bench_ifpc_angle};
        std::vector<double> t[4];
        double sink = 0.0;
        for (long done = 0; done < reps; done += block)
            for (int k = 0; k < 4; ++k)
                for (long i = done; i < std::min(reps, done + block); ++i) {
                    const auto &s = states[(size_t)i % ns];
                    const double t0 = now();
                    kernels[k](s.data(), s.data() + nj, k % 2 ? out_ifpc.data() : out_pin.data());
                    t[k].push_back(now() - t0);
                    sink += out_pin[0] + out_ifpc[0];
                }
        for (int k = 0; k < 4; ++k) {
            std::sort(t[k].begin(), t[k].end());
            const size_t n = t[k].size();
            std::printf("time %s median_us %.4f p10_us %.4f p90_us %.4f n %zu\n", names[k], 1e6 * t[k][n / 2],
                        1e6 * t[k][n / 10], 1e6 * t[k][(9 * n) / 10], n);
        }
        std::printf("checksum %.6g\n", sink);
        return 0;
    }

    if (mode == "count" && argc > 6) {  // CALLS calls of one kernel (run under callgrind)
        const std::string k = argv[5];
        const long calls = std::atol(argv[6]);
        const Kernel kernel = k == "full" ? bench_pinocchio_terms : k == "angle" ? bench_pinocchio_angle
                              : k == "ifpc_angle" ? bench_ifpc_angle : bench_ifpc_terms;
        // one warm-up call of each, outside the counted functions (lazy binding, first touches)
        pt.compute(states[0].data(), states[0].data() + nj, out_pin.data(), true);
        ifpc_bench_terms(states[0].data(), states[0].data() + nj, out_ifpc.data());
        ifpc_bench_terms_angle(states[0].data(), states[0].data() + nj, out_ifpc.data());
        for (long i = 0; i < calls; ++i) {
            const auto &s = states[(size_t)i % ns];
            kernel(s.data(), s.data() + nj, k.rfind("ifpc", 0) == 0 ? out_ifpc.data() : out_pin.data());
        }
        std::printf("count %s calls %ld\n", k.c_str(), calls);
        return 0;
    }
    std::fprintf(stderr, "unknown mode %s\n", mode.c_str());
    return 1;
}
