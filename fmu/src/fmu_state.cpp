// FMU states of the HER instance, for FMI 2.0 and 3.0: the snapshot, the library's table of live states
// (handles are looked up before they are dereferenced) and the byte layout of serialized states.
// Get/set of a state reuse an existing snapshot without allocation when the importer passes one back;
// a new snapshot (and its registry entry) is allocated once.
#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <new>
#include <type_traits>
#include <unordered_map>
#include <utility>

#include "instance.hpp"

namespace her::fmi {
namespace {

// ---- byte layout of a serialized FMU state --------------------------------------------------------
// offset  size  field
//  0       8    magic "HERFMUST"
//  8       4    format version (kFormatVersion)
// 12       4    byte-order mark 0x01020304 (native order)
// 16       8    layout hash: FNV-1a of the GUID / instantiation token and every variable's name and type
// 24       8    total size in bytes, checksum included
// 32       ..   payload: phase u32, flags 4 x u8 (plant_ready, stop_time_defined, terminated, 0),
//               (flag 2: 1 for a Model Exchange instance's state; flag 3 is the stop reason: 0 none, else
//               the StepStatus of the discarded step),
//               f64 time, start_time, stop_time, last_successful_time, T1, T2,
//               HerState f64 time_s, q[6], energy_J, energy_cmd_J, damper_J, d_guess_m[2], z[4],
//               shaft_J, electric_J, joule_J, friction_J, gear_J (format 2: the extended plant's drive states),
//               every parameter in table order: Real f64, Integer i32, Boolean u8, String u32 length + bytes
// end-8    8    FNV-1a checksum of all preceding bytes
constexpr char kMagic[8] = {'H', 'E', 'R', 'F', 'M', 'U', 'S', 'T'};
constexpr std::uint32_t kFormatVersion = 2;
constexpr std::uint32_t kByteOrderMark = 0x01020304u;
constexpr std::size_t kHeaderSize = 32;

// Guard: the serializer writes HerState field by field; a new field must be added to it.
struct HerStateLayout {
    double time_s;
    Eigen::Matrix<double, 6, 1> q;
    double energy_J, energy_cmd_J, damper_J;
    double d_guess_m[2];
    Eigen::Matrix<double, 4, 1> z;
    double shaft_J, electric_J, joule_J, friction_J, gear_J;
};
static_assert(sizeof(HerState) == sizeof(HerStateLayout),
              "HerState changed: update the FMU state serializer in fmu_state.cpp");

constexpr std::uint64_t kFnvOffset = 1469598103934665603ull;
constexpr std::uint64_t kFnvPrime = 1099511628211ull;

std::uint64_t fnv1a(const void* data, std::size_t n, std::uint64_t h = kFnvOffset) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * kFnvPrime;
    return h;
}

std::uint64_t layout_hash(const char* token) {
    std::uint64_t h = fnv1a(token, std::strlen(token));
    for (const VarInfo& v : kVariables) {
        h = fnv1a(v.name, std::strlen(v.name) + 1, h);
        const auto t = static_cast<unsigned char>(v.type);
        h = fnv1a(&t, 1, h);
    }
    return h;
}

class Writer {
public:
    explicit Writer(unsigned char* out) : out_(out) {}
    template <class T> void put(const T& v) {
        static_assert(std::is_trivially_copyable_v<T>);
        if (out_) std::memcpy(out_ + n_, &v, sizeof v);
        n_ += sizeof v;
    }
    void bytes(const void* p, std::size_t k) {
        if (out_ && k) std::memcpy(out_ + n_, p, k);
        n_ += k;
    }
    std::size_t size() const { return n_; }
    unsigned char* data() const { return out_; }

private:
    unsigned char* out_;
    std::size_t n_ = 0;
};

class Reader {
public:
    Reader(const unsigned char* in, std::size_t n) : in_(in), n_(n) {}
    template <class T> bool get(T& v) {
        if (n_ - pos_ < sizeof v) return false;
        std::memcpy(&v, in_ + pos_, sizeof v);
        pos_ += sizeof v;
        return true;
    }
    bool real(double& v) { return get(v) && std::isfinite(v); }
    bool flag(bool& v) {
        std::uint8_t b = 0;
        if (!get(b) || b > 1) return false;
        v = b == 1;
        return true;
    }
    bool string(std::string& s, std::size_t max_len) {
        std::uint32_t len = 0;
        if (!get(len) || len > max_len || n_ - pos_ < len) return false;
        s.assign(reinterpret_cast<const char*>(in_ + pos_), len);
        pos_ += len;
        return true;
    }
    std::size_t pos() const { return pos_; }

private:
    const unsigned char* in_;
    std::size_t n_, pos_ = 0;
};

/// Writes or sizes (out == nullptr) the serialized form of s.
std::size_t write_snapshot(const Snapshot& s, const char* token, unsigned char* out) {
    Writer w(out);
    w.bytes(kMagic, sizeof kMagic);
    w.put(kFormatVersion);
    w.put(kByteOrderMark);
    w.put(layout_hash(token));
    const std::size_t total_at = w.size();
    w.put(std::uint64_t{0});  // total size, patched below
    w.put(static_cast<std::uint32_t>(s.phase));
    const std::uint8_t flags[4] = {s.plant_ready, s.stop_time_defined, s.model_exchange, s.stop_reason};
    w.bytes(flags, sizeof flags);
    for (double v : {s.time, s.start_time, s.stop_time, s.last_successful_time, s.torque[0], s.torque[1]}) w.put(v);
    const HerState& st = s.plant_state;
    w.put(st.time_s);
    for (int i = 0; i < 6; ++i) w.put(st.q[i]);
    for (double v : {st.energy_J, st.energy_cmd_J, st.damper_J, st.d_guess_m[0], st.d_guess_m[1]}) w.put(v);
    for (int i = 0; i < 4; ++i) w.put(st.z[i]);
    for (double v : {st.shaft_J, st.electric_J, st.joule_J, st.friction_J, st.gear_J}) w.put(v);
    HerParams params = s.params;
    TerrainSpec terrain = s.terrain;
    double torque[2] = {0.0, 0.0};
    const double F_hold = 0.0;
    HerOutputs outputs;
    Bindings b{&params, &terrain, torque, &outputs, &F_hold};
    for (const VarInfo& v : kVariables) {
        if (v.causality != Causality::parameter) continue;
        visit_variable(v.vr, b, [&](auto&& x) {
            using T = std::decay_t<decltype(x)>;
            if constexpr (std::is_same_v<T, double>) w.put(x);
            else if constexpr (std::is_same_v<T, TerrainKind> || std::is_same_v<T, int>) w.put(static_cast<std::int32_t>(x));
            else if constexpr (std::is_same_v<T, bool>) w.put(static_cast<std::uint8_t>(x ? 1 : 0));
            else if constexpr (std::is_same_v<T, std::string>) {
                w.put(static_cast<std::uint32_t>(x.size()));
                w.bytes(x.data(), x.size());
            }
            return 0;
        });
    }
    const std::uint64_t total = w.size() + sizeof(std::uint64_t);
    if (out) {
        std::memcpy(out + total_at, &total, sizeof total);
        const std::uint64_t sum = fnv1a(out, w.size());
        w.put(sum);
    } else {
        w.put(std::uint64_t{0});
    }
    return w.size();
}

/// Same parameter values (compared through the table).
bool same_parameters(const HerParams& pa, const TerrainSpec& ta, const HerParams& pb, const TerrainSpec& tb) {
    HerParams a_params = pa, b_params = pb;
    TerrainSpec a_terrain = ta, b_terrain = tb;
    double torque[2] = {0.0, 0.0};
    const double F_hold = 0.0;
    HerOutputs outputs;
    Bindings a{&a_params, &a_terrain, torque, &outputs, &F_hold};
    Bindings b{&b_params, &b_terrain, torque, &outputs, &F_hold};
    for (const VarInfo& v : kVariables) {
        if (v.causality != Causality::parameter) continue;
        const bool same = visit_variable(v.vr, a, [&](auto&& x) {
            return visit_variable(v.vr, b, [&](auto&& y) {
                if constexpr (std::is_same_v<std::decay_t<decltype(x)>, std::decay_t<decltype(y)>>) return x == y;
                else return false;
            });
        });
        if (!same) return false;
    }
    return true;
}

}  // namespace

// ---- serialization --------------------------------------------------------------------------------

std::size_t serialized_size(const Snapshot& s, const char* token) { return write_snapshot(s, token, nullptr); }

void serialize(const Snapshot& s, const char* token, unsigned char* out) { write_snapshot(s, token, out); }

std::string deserialize(const unsigned char* in, std::size_t size, const char* token, Snapshot& s) {
    if (in == nullptr) return "the serialized state is a null pointer";
    if (size < kHeaderSize + sizeof(std::uint64_t))
        return "the serialized state is truncated (" + std::to_string(size) + " bytes, less than the header)";
    Reader r(in, size);
    char magic[8];
    std::uint32_t version = 0, bom = 0;
    std::uint64_t hash = 0, total = 0;
    r.get(magic);
    r.get(version);
    r.get(bom);
    r.get(hash);
    r.get(total);
    if (std::memcmp(magic, kMagic, sizeof kMagic) != 0) return "the serialized state was not made by the HER FMU (bad magic)";
    if (bom != kByteOrderMark) return "the serialized state comes from a platform with another byte order";
    if (version != kFormatVersion)
        return "the serialized state has format version " + std::to_string(version) + ", this FMU reads version " +
               std::to_string(kFormatVersion);
    if (hash != layout_hash(token))
        return "the serialized state belongs to another HER FMU (FMI standard, GUID or variables differ)";
    if (total > size)
        return "the serialized state is truncated (" + std::to_string(size) + " bytes, its header says " +
               std::to_string(total) + ")";
    if (total < kHeaderSize + sizeof(std::uint64_t)) return "the serialized state is corrupted (impossible size)";
    std::uint64_t sum = 0;
    std::memcpy(&sum, in + total - sizeof sum, sizeof sum);
    if (sum != fnv1a(in, total - sizeof sum)) return "the serialized state is corrupted (checksum mismatch)";

    Reader p(in, total - sizeof sum);
    Snapshot out;
    for (std::size_t k = 0; k < kHeaderSize; ++k) {
        std::uint8_t skip = 0;
        p.get(skip);
    }
    std::uint32_t phase = 0;
    std::uint8_t flags[4] = {0, 0, 0, 0};
    bool ok = p.get(phase) && p.get(flags);
    if (!ok || !known_phase(phase)) return "the serialized state is corrupted (bad instance state)";
    if (flags[0] > 1 || flags[1] > 1 || flags[2] > 1 || flags[3] > static_cast<std::uint8_t>(StepStatus::Diverged))
        return "the serialized state is corrupted (bad flag)";
    out.phase = phase;
    out.plant_ready = flags[0] == 1;
    out.stop_time_defined = flags[1] == 1;
    out.model_exchange = flags[2] == 1;
    out.stop_reason = flags[3];
    HerState& st = out.plant_state;
    ok = p.real(out.time) && p.real(out.start_time) && p.real(out.stop_time) && p.real(out.last_successful_time) &&
         p.real(out.torque[0]) && p.real(out.torque[1]) && p.real(st.time_s);
    for (int i = 0; i < 6 && ok; ++i) ok = p.real(st.q[i]);
    ok = ok && p.real(st.energy_J) && p.real(st.energy_cmd_J) && p.real(st.damper_J) && p.real(st.d_guess_m[0]) &&
         p.real(st.d_guess_m[1]);
    for (int i = 0; i < 4 && ok; ++i) ok = p.real(st.z[i]);
    ok = ok && p.real(st.shaft_J) && p.real(st.electric_J) && p.real(st.joule_J) && p.real(st.friction_J) &&
         p.real(st.gear_J);
    if (!ok) return "the serialized state is corrupted (a time, input or plant state is missing or not finite)";
    double torque[2] = {0.0, 0.0};
    const double F_hold = 0.0;
    HerOutputs outputs;
    Bindings b{&out.params, &out.terrain, torque, &outputs, &F_hold};
    for (const VarInfo& v : kVariables) {
        if (v.causality != Causality::parameter) continue;
        const bool good = visit_variable(v.vr, b, [&](auto&& x) {
            using T = std::remove_reference_t<decltype(x)>;
            if constexpr (std::is_same_v<T, double>) {
                return p.real(x);
            } else if constexpr (std::is_same_v<T, TerrainKind>) {
                std::int32_t k = 0;
                if (!p.get(k)) return false;
                x = static_cast<TerrainKind>(k);
                return true;
            } else if constexpr (std::is_same_v<T, int>) {
                std::int32_t k = 0;
                if (!p.get(k)) return false;
                x = k;
                return true;
            } else if constexpr (std::is_same_v<T, bool>) {
                return p.flag(x);
            } else if constexpr (std::is_same_v<T, std::string>) {
                return p.string(x, total);
            } else {
                return false;
            }
        });
        if (!good) return std::string("the serialized state is corrupted (parameter ") + v.name + ")";
    }
    if (p.pos() != total - sizeof sum) return "the serialized state is corrupted (unexpected trailing bytes)";
    const std::string bad = validate(out.terrain);
    if (!bad.empty()) return "the serialized state is corrupted (" + bad + ")";
    s = std::move(out);
    return "";
}

// ---- FMU state ------------------------------------------------------------------------------------

namespace {

/// Every live FMU state of this library with the instance that made it. A handle is looked up here
/// before it is dereferenced, so a freed, foreign or garbage pointer is refused without being read
/// (checking a tag inside the pointee read freed memory). States stay usable by every instance of the
/// library (FMI importers may restore one instance's state in another); FreeInstance frees those
/// its instance still owns. The one process-wide table of the FMU; a mutex guards it for instances
/// used from several threads.
struct StateRegistry {
    std::mutex mutex;
    std::unordered_map<const Snapshot*, const Instance*> owner;
};

StateRegistry& state_registry() {
    static StateRegistry r;
    return r;
}

bool is_live_state(const Snapshot* s) {
    StateRegistry& r = state_registry();
    const std::lock_guard<std::mutex> lock(r.mutex);
    return r.owner.count(s) != 0;
}

/// Takes ownership of a new state; registers it or throws std::bad_alloc (then it is deleted).
Snapshot* register_state(std::unique_ptr<Snapshot> s, const Instance* owner) {
    StateRegistry& r = state_registry();
    const std::lock_guard<std::mutex> lock(r.mutex);
    r.owner.emplace(s.get(), owner);
    return s.release();
}

void release_state(Snapshot* s) {
    {
        StateRegistry& r = state_registry();
        const std::lock_guard<std::mutex> lock(r.mutex);
        r.owner.erase(s);
    }
    s->tag = 0;
    delete s;
}

}  // namespace

void Instance::free_owned_states() noexcept {
    StateRegistry& r = state_registry();
    const std::lock_guard<std::mutex> lock(r.mutex);
    for (auto it = r.owner.begin(); it != r.owner.end();) {
        if (it->second == this) {
            Snapshot* s = const_cast<Snapshot*>(it->first);
            it = r.owner.erase(it);
            s->tag = 0;
            delete s;
        } else {
            ++it;
        }
    }
}

Snapshot* Instance::snapshot_from(void* state, const char* fn) const {
    auto* s = static_cast<Snapshot*>(state);
    if (null_pointer(s, fn, "FMUstate")) return nullptr;
    if (!is_live_state(s)) {
        error(fn, "FMUstate was not made by this FMU (or was already freed)");
        return nullptr;
    }
    return s;
}

void Instance::take(Snapshot& s) const {
    s.phase = phase_;
    s.params = params_;
    s.terrain = terrain_;
    s.torque[0] = torque_[0];
    s.torque[1] = torque_[1];
    s.plant_ready = plant_ready_;
    s.plant_state = plant_ready_ ? plant_.state() : HerState{};
    s.time = time_;
    s.start_time = start_time_;
    s.stop_time = stop_time_;
    s.last_successful_time = last_successful_time_;
    s.stop_time_defined = stop_time_defined_;
    s.stop_reason = static_cast<std::uint8_t>(stop_reason_);
    s.model_exchange = model_exchange_;
}

Status Instance::restore(const Snapshot& s, const char* fn) {
    if (s.model_exchange != model_exchange_)
        return error(fn, s.model_exchange ? "the FMU state was made by a Model Exchange instance, this one is Co-Simulation"
                                          : "the FMU state was made by a Co-Simulation instance, this one is Model Exchange");
    if (s.plant_ready) {
        if (!plant_ready_ || !same_parameters(params_, terrain_, s.params, s.terrain)) {
            params_ = s.params;
            terrain_ = s.terrain;
            plant_ready_ = false;
            const Status st = ensure_plant(fn);
            if (st != kOK) return st;
        }
        plant_.set_state(s.plant_state);
        plant_.set_torques(s.torque[0], s.torque[1]);
    } else {
        plant_ready_ = false;
    }
    params_ = s.params;
    terrain_ = s.terrain;
    torque_[0] = s.torque[0];
    torque_[1] = s.torque[1];
    time_ = s.time;
    start_time_ = s.start_time;
    stop_time_ = s.stop_time;
    last_successful_time_ = s.last_successful_time;
    stop_time_defined_ = s.stop_time_defined;
    stop_reason_ = StepStatus::Ok;
    if (s.plant_ready && s.stop_reason != 0) latch_stop(static_cast<StepStatus>(s.stop_reason));
    phase_ = s.phase;
    return kOK;
}

Status Instance::get_fmu_state(void** state, const char* fn) {
    if (null_pointer(state, fn, "FMUstate")) return kError;
    Snapshot* s = nullptr;
    if (*state != nullptr) {
        s = snapshot_from(*state, fn);
        if (s == nullptr) return kError;
    } else {
        s = register_state(std::make_unique<Snapshot>(), this);
    }
    take(*s);
    *state = s;
    return kOK;
}

Status Instance::set_fmu_state(void* state, const char* fn) {
    const Snapshot* s = snapshot_from(state, fn);
    if (s == nullptr) return kError;
    return restore(*s, fn);
}

Status Instance::free_fmu_state(void** state, const char* fn) {
    if (state == nullptr || *state == nullptr) return kOK;
    Snapshot* s = snapshot_from(*state, fn);
    if (s == nullptr) return kError;
    release_state(s);
    *state = nullptr;
    return kOK;
}

Status Instance::serialized_fmu_state_size(void* state, std::size_t* size, const char* fn) {
    if (null_pointer(size, fn, "size")) return kError;
    const Snapshot* s = snapshot_from(state, fn);
    if (s == nullptr) return kError;
    *size = serialized_size(*s, standard_.token);
    return kOK;
}

Status Instance::serialize_fmu_state(void* state, unsigned char out[], std::size_t size, const char* fn) {
    const Snapshot* s = snapshot_from(state, fn);
    if (s == nullptr) return kError;
    if (null_pointer(out, fn, "serializedState")) return kError;
    const std::size_t need = serialized_size(*s, standard_.token);
    if (size < need) {
        log(kError, "%s: the buffer holds %zu bytes, the state needs %zu (%s)", fn, size, need,
            standard_.size_function);
        return kError;
    }
    serialize(*s, standard_.token, out);
    return kOK;
}

Status Instance::deserialize_fmu_state(const unsigned char in[], std::size_t size, void** state, const char* fn) {
    if (null_pointer(state, fn, "FMUstate")) return kError;
    Snapshot* target = nullptr;
    if (*state != nullptr) {
        target = snapshot_from(*state, fn);
        if (target == nullptr) return kError;
    }
    Snapshot parsed;
    const std::string bad = deserialize(in, size, standard_.token, parsed);
    if (!bad.empty()) return error(fn, bad.c_str());
    if (target == nullptr) target = register_state(std::make_unique<Snapshot>(), this);
    *target = std::move(parsed);
    *state = target;
    return kOK;
}

}  // namespace her::fmi
