// Pinocchio's own algorithms on casadi::SX, for any tree model given at run time.
//
// Part of par4_pino (par4_pino/complete/symbolic.py builds and runs it; see docs/theory.md).
// Built once per (source, Pinocchio, CasADi, compiler, flags) into the compiled-artefact cache;
// the robot is not compiled in: it arrives as a serialised pinocchio::Model, so a new robot
// (or an edited model, e.g. a merged helical joint) needs no new C++ build.
//
// Usage:
//   par4_tree_generator MODEL_BIN OUT_DIR [FRAME ...]
//
//   MODEL_BIN  pinocchio::Model written by Python's Model.saveToBinary
//   OUT_DIR    existing directory; every Function is written as OUT_DIR/<name>.casadi
//   FRAME      frame names (model.frames[*].name); 'tree_frames' reports these points
//
// Functions written (SX, so calling them on SX symbols inlines them into larger expressions):
//   tree_mass_matrix (q) -> M         crba, both triangles filled (nv x nv)
//   tree_bias        (q, v) -> b      nonLinearEffects: C(q, v) v + g(q) (nv)
//   tree_gravity     (q) -> g         computeGeneralizedGravity (nv)
//   tree_rnea        (q, v, a) -> tau rnea (nv)
//   tree_frames      (q, v) -> p, J, gamma
//       p      3 x k  world positions of the frames' origins
//       J      3k x nv linear LOCAL_WORLD_ALIGNED frame Jacobians, frame-major rows
//       gamma  3 x k  classical linear accelerations at a = 0 (the drift dJ/dt v)
//   tree_regressor   (q, v, a) -> Y   computeJointTorqueRegressor (nv x 10 (njoints - 1)):
//                                     tau = Y pi, pi the joints' inertial parameters
//   tree_energy      (q, v) -> T, V   kinetic and potential energy
//
// Each written file is reported on stdout as "wrote <name> <n_instructions>"; errors go to
// stderr with a non-zero exit status.

#include <pinocchio/autodiff/casadi.hpp>  // first: it configures Pinocchio for casadi::SX

#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/energy.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <cstdlib>
#include <exception>
#include <iostream>
#include <string>
#include <vector>

namespace
{
  using SX = casadi::SX;
  using ModelD = pinocchio::Model;
  using ModelS = pinocchio::ModelTpl<SX>;
  using DataS = pinocchio::DataTpl<SX>;
  using VectorS = Eigen::Matrix<SX, Eigen::Dynamic, 1>;

  // Eigen vector of SX scalars bound to the entries of the symbolic column `sym`.
  VectorS bind(const SX & sym)
  {
    VectorS out(sym.size1());
    for (casadi_int i = 0; i < sym.size1(); ++i)
      out[i] = sym(i);
    return out;
  }

  // Eigen expression -> SX matrix, structural zeros dropped.
  template<typename Derived>
  SX to_sx(const Eigen::MatrixBase<Derived> & m)
  {
    SX out;
    pinocchio::casadi::copy(m, out);
    return SX::sparsify(out);
  }

  void save(
    const std::string & dir,
    const std::string & name,
    const std::vector<SX> & in,
    const std::vector<SX> & out,
    const std::vector<std::string> & in_names,
    const std::vector<std::string> & out_names)
  {
    casadi::Dict opts;
    opts["cse"] = true;
    casadi::Function f(name, in, out, in_names, out_names, opts);
    f.save(dir + "/" + name + ".casadi");
    std::cout << "wrote " << name << " " << f.n_instructions() << std::endl;
  }

  int run(int argc, char ** argv)
  {
    const std::vector<std::string> pos(argv + 1, argv + argc);
    if (pos.size() < 2)
    {
      std::cerr << "usage: " << argv[0] << " MODEL_BIN OUT_DIR [FRAME ...]" << std::endl;
      return 2;
    }
    const std::string model_path = pos[0], out_dir = pos[1];
    ModelD model;
    model.loadFromBinary(model_path);

    std::vector<pinocchio::FrameIndex> frames;
    for (std::size_t k = 2; k < pos.size(); ++k)
    {
      if (!model.existFrame(pos[k]))
      {
        std::cerr << "no frame named '" << pos[k] << "' in model '" << model.name << "'"
                  << std::endl;
        return 3;
      }
      frames.push_back(model.getFrameId(pos[k]));
    }

    const ModelS ad_model = model.cast<SX>();
    const SX q_sym = SX::sym("q", model.nq), v_sym = SX::sym("v", model.nv),
             a_sym = SX::sym("a", model.nv);
    const VectorS q = bind(q_sym), v = bind(v_sym), a = bind(a_sym);
    const VectorS zero = VectorS::Constant(model.nv, SX(0.0));

    {  // mass matrix: crba fills the upper triangle
      DataS data(ad_model);
      pinocchio::crba(ad_model, data, q, pinocchio::Convention::WORLD);
      data.M.triangularView<Eigen::StrictlyLower>() =
        data.M.transpose().triangularView<Eigen::StrictlyLower>();
      save(out_dir, "tree_mass_matrix", {q_sym}, {to_sx(data.M)}, {"q"}, {"M"});
    }
    {
      DataS data(ad_model);
      pinocchio::nonLinearEffects(ad_model, data, q, v);
      save(out_dir, "tree_bias", {q_sym, v_sym}, {to_sx(data.nle)}, {"q", "v"}, {"b"});
    }
    {
      DataS data(ad_model);
      pinocchio::computeGeneralizedGravity(ad_model, data, q);
      save(out_dir, "tree_gravity", {q_sym}, {to_sx(data.g)}, {"q"}, {"g"});
    }
    {
      DataS data(ad_model);
      pinocchio::rnea(ad_model, data, q, v, a);
      save(
        out_dir, "tree_rnea", {q_sym, v_sym, a_sym}, {to_sx(data.tau)}, {"q", "v", "a"}, {"tau"});
    }
    {  // frames: positions, linear Jacobians and drifts (classical accelerations at a = 0)
      DataS data(ad_model);
      pinocchio::computeJointJacobians(ad_model, data, q);
      pinocchio::forwardKinematics(ad_model, data, q, v, zero);
      const Eigen::Index k = static_cast<Eigen::Index>(frames.size());
      Eigen::Matrix<SX, 3, Eigen::Dynamic> p(3, k), gamma(3, k);
      Eigen::Matrix<SX, Eigen::Dynamic, Eigen::Dynamic> J(3 * k, model.nv);
      Eigen::Matrix<SX, 6, Eigen::Dynamic> Jf(6, model.nv);
      for (Eigen::Index i = 0; i < k; ++i)
      {
        const pinocchio::FrameIndex fid = frames[static_cast<std::size_t>(i)];
        const auto & oMf = pinocchio::updateFramePlacement(ad_model, data, fid);
        p.col(i) = oMf.translation();
        gamma.col(i) = pinocchio::getFrameClassicalAcceleration(
                         ad_model, data, fid, pinocchio::LOCAL_WORLD_ALIGNED)
                         .linear();
        Jf.setConstant(SX(0.0));
        pinocchio::getFrameJacobian(ad_model, data, fid, pinocchio::LOCAL_WORLD_ALIGNED, Jf);
        J.middleRows(3 * i, 3) = Jf.topRows(3);
      }
      save(
        out_dir, "tree_frames", {q_sym, v_sym}, {to_sx(p), to_sx(J), to_sx(gamma)}, {"q", "v"},
        {"p", "J", "gamma"});
    }
    {
      DataS data(ad_model);
      pinocchio::computeJointTorqueRegressor(ad_model, data, q, v, a);
      save(
        out_dir, "tree_regressor", {q_sym, v_sym, a_sym}, {to_sx(data.jointTorqueRegressor)},
        {"q", "v", "a"}, {"Y"});
    }
    {
      DataS data(ad_model);
      const SX T = pinocchio::computeKineticEnergy(ad_model, data, q, v);
      const SX V = pinocchio::computePotentialEnergy(ad_model, data, q);
      save(out_dir, "tree_energy", {q_sym, v_sym}, {T, V}, {"q", "v"}, {"T", "V"});
    }
    return 0;
  }
} // namespace

int main(int argc, char ** argv)
{
  try
  {
    return run(argc, argv);
  }
  catch (const std::exception & exc)
  {
    std::cerr << "par4_tree_generator: " << exc.what() << std::endl;
    return 1;
  }
}
