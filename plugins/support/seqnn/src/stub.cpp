#include <vita_seqnn/model_file.hpp>
#include <vita_seqnn/train.hpp>
#include <stdexcept>
namespace vita::seqnn {
[[noreturn]] static void ni() { throw std::logic_error("not implemented"); }
std::string model_name(const Architecture&) { ni(); }
void set_model_name(Architecture&, const std::string&) { ni(); }
void validate(const Architecture&) { ni(); }
std::uint64_t Rng::next() { ni(); }
double Rng::uniform() { ni(); }
std::size_t Rng::below(std::size_t) { ni(); }
Network::Network(const Architecture&, std::uint64_t) { ni(); }
Eigen::Index Network::parameter_count() const { ni(); }
void Network::set_inputs(std::vector<std::string>) { ni(); }
void Network::set_normalisation(Eigen::RowVectorXd, Eigen::RowVectorXd) { ni(); }
double Network::predict(const Sequence&) const { ni(); }
Eigen::VectorXd Network::predict(const std::vector<Sequence>&) const { ni(); }
Eigen::VectorXd Network::encode(const Sequence&) const { ni(); }
double Network::logit(const Sequence&) const { ni(); }
double Network::loss_and_gradient(const std::vector<const Sequence*>&, const std::vector<int>&, const std::vector<double>&, std::vector<Eigen::MatrixXd>&, std::uint64_t) const { ni(); }
double Network::loss(const std::vector<const Sequence*>&, const std::vector<int>&, const std::vector<double>&) const { ni(); }
Adam::Adam(const Network&, double, double, double, double) { ni(); }
void Adam::step(Network&, const std::vector<Eigen::MatrixXd>&) { ni(); }
double clip_gradient_norm(std::vector<Eigen::MatrixXd>&, double) { ni(); }
History fit(Network&, const std::vector<Sequence>&, const std::vector<int>&, const FitOptions&, const std::vector<double>&) { ni(); }
std::array<double, 2> balanced_class_weights(const std::vector<int>&) { ni(); }
const Network& Model::network(const std::string&) const { ni(); }
void save_model(const std::filesystem::path&, const Model&) { ni(); }
Model load_model(const std::filesystem::path&) { ni(); }
Model load_model(const std::filesystem::path&, const std::map<std::string, std::vector<std::string>>&) { ni(); }
}
