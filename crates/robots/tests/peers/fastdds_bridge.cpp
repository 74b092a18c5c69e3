// A Fast DDS participant driven through standard input and output, so the
// ROS 2 driver's tests can put a peer on eProsima Fast DDS (Debian's
// libfastrtps-dev) beside the one on Cyclone DDS. It carries serialized
// samples (CDR with their encapsulation header) and their sample identities,
// which is how rmw_fastrtps pairs a service's replies with its requests; the
// messages themselves are read and written by the Python side.
//
//     fastdds_bridge DOMAIN
//
// Lines in (one entity or sample each):
//     reader NAME TOPIC TYPE QOS        QOS: service | sensor | status
//     writer NAME TOPIC TYPE QOS
//     start                             -> prints "ready" once all exist
//     write NAME HEX [GUID SEQ]         GUID SEQ: the related sample identity
// Lines out:
//     sample NAME HEX GUID SEQ RELATED_GUID RELATED_SEQ
// GUIDs are 32 hex digits, sequence numbers decimal. Only 127.0.0.1 is used.
// It ends when its standard input closes.

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/rtps/common/WriteParams.h>

#include <cstdio>
#include <cstring>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

using namespace eprosima::fastdds::dds;
using eprosima::fastrtps::rtps::GUID_t;
using eprosima::fastrtps::rtps::SampleIdentity;
using eprosima::fastrtps::rtps::SequenceNumber_t;
using eprosima::fastrtps::rtps::SerializedPayload_t;
using eprosima::fastrtps::rtps::WriteParams;

namespace {

std::mutex out_lock;

// A sample as bytes: the encapsulation header, then the CDR body.
struct Raw {
    std::vector<unsigned char> bytes;
};

// A type that carries bytes under any name (the ROS 2 type's DDS name).
class RawType : public TopicDataType {
public:
    explicit RawType(const std::string& name) {
        setName(name.c_str());
        m_typeSize = 1 << 16;
        m_isGetKeyDefined = false;
    }
    bool serialize(void* data, SerializedPayload_t* payload) override {
        auto* raw = static_cast<Raw*>(data);
        if (raw->bytes.size() < 4 || raw->bytes.size() > payload->max_size) {
            return false;
        }
        std::memcpy(payload->data, raw->bytes.data(), raw->bytes.size());
        payload->length = static_cast<uint32_t>(raw->bytes.size());
        payload->encapsulation = raw->bytes[1] == 1 ? CDR_LE : CDR_BE;
        return true;
    }
    bool deserialize(SerializedPayload_t* payload, void* data) override {
        auto* raw = static_cast<Raw*>(data);
        raw->bytes.assign(payload->data, payload->data + payload->length);
        return true;
    }
    std::function<uint32_t()> getSerializedSizeProvider(void* data) override {
        return [data]() { return static_cast<uint32_t>(static_cast<Raw*>(data)->bytes.size()); };
    }
    void* createData() override { return new Raw(); }
    void deleteData(void* data) override { delete static_cast<Raw*>(data); }
    bool getKey(void*, eprosima::fastrtps::rtps::InstanceHandle_t*, bool) override { return false; }
};

std::string hex(const unsigned char* p, size_t n) {
    static const char* digits = "0123456789abcdef";
    std::string s;
    s.reserve(2 * n);
    for (size_t i = 0; i < n; ++i) {
        s.push_back(digits[p[i] >> 4]);
        s.push_back(digits[p[i] & 15]);
    }
    return s;
}

std::vector<unsigned char> unhex(const std::string& s) {
    std::vector<unsigned char> out(s.size() / 2);
    for (size_t i = 0; i < out.size(); ++i) {
        out[i] = static_cast<unsigned char>(std::stoi(s.substr(2 * i, 2), nullptr, 16));
    }
    return out;
}

std::string guid_hex(const GUID_t& g) {
    unsigned char b[16];
    std::memcpy(b, g.guidPrefix.value, 12);
    std::memcpy(b + 12, g.entityId.value, 4);
    return hex(b, 16);
}

GUID_t guid_from(const std::string& s) {
    GUID_t g;
    auto b = unhex(s);
    if (b.size() == 16) {
        std::memcpy(g.guidPrefix.value, b.data(), 12);
        std::memcpy(g.entityId.value, b.data() + 12, 4);
    }
    return g;
}

int64_t seq_value(const SequenceNumber_t& s) {
    return (static_cast<int64_t>(s.high) << 32) | s.low;
}

// Prints every sample a reader takes.
class Printer : public DataReaderListener {
public:
    explicit Printer(std::string name) : name_(std::move(name)) {}
    void on_data_available(DataReader* reader) override {
        Raw raw;
        SampleInfo info;
        while (reader->take_next_sample(&raw, &info) == ReturnCode_t::RETCODE_OK) {
            if (!info.valid_data) {
                continue;
            }
            std::lock_guard<std::mutex> guard(out_lock);
            std::cout << "sample " << name_ << " " << hex(raw.bytes.data(), raw.bytes.size()) << " "
                      << guid_hex(info.sample_identity.writer_guid()) << " "
                      << seq_value(info.sample_identity.sequence_number()) << " "
                      << guid_hex(info.related_sample_identity.writer_guid()) << " "
                      << seq_value(info.related_sample_identity.sequence_number()) << std::endl;
        }
    }

private:
    std::string name_;
};

// The QoS of the ROS 2 profiles the controllers use.
void apply(const std::string& kind, ReliabilityQosPolicy& reliability, DurabilityQosPolicy& durability,
           HistoryQosPolicy& history) {
    reliability.kind = kind == "sensor" ? BEST_EFFORT_RELIABILITY_QOS : RELIABLE_RELIABILITY_QOS;
    durability.kind = kind == "status" ? TRANSIENT_LOCAL_DURABILITY_QOS : VOLATILE_DURABILITY_QOS;
    history.kind = KEEP_LAST_HISTORY_QOS;
    history.depth = kind == "service" ? 10 : 1;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 2) {
        std::cerr << "usage: fastdds_bridge DOMAIN" << std::endl;
        return 2;
    }
    DomainParticipantQos pqos;
    pqos.name("fastdds_bridge");
    auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
    udp->interfaceWhiteList.push_back("127.0.0.1");
    pqos.transport().use_builtin_transports = false;
    pqos.transport().user_transports.push_back(udp);
    auto* participant = DomainParticipantFactory::get_instance()->create_participant(std::atoi(argv[1]), pqos);
    if (participant == nullptr) {
        std::cerr << "no participant" << std::endl;
        return 1;
    }
    Publisher* publisher = participant->create_publisher(PUBLISHER_QOS_DEFAULT);
    Subscriber* subscriber = participant->create_subscriber(SUBSCRIBER_QOS_DEFAULT);
    std::map<std::string, Topic*> topics;
    std::map<std::string, DataWriter*> writers;
    std::vector<std::unique_ptr<Printer>> printers;
    auto topic = [&](const std::string& name, const std::string& type) {
        auto found = topics.find(name);
        if (found != topics.end()) {
            return found->second;
        }
        TypeSupport support(new RawType(type));
        support.register_type(participant);
        Topic* t = participant->create_topic(name, type, TOPIC_QOS_DEFAULT);
        topics[name] = t;
        return t;
    };
    std::string line;
    while (std::getline(std::cin, line)) {
        std::istringstream words(line);
        std::string verb, name;
        words >> verb >> name;
        if (verb == "reader" || verb == "writer") {
            std::string topic_name, type, qos;
            words >> topic_name >> type >> qos;
            Topic* t = topic(topic_name, type);
            if (verb == "reader") {
                DataReaderQos q = DATAREADER_QOS_DEFAULT;
                apply(qos, q.reliability(), q.durability(), q.history());
                q.endpoint().history_memory_policy =
                    eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
                printers.push_back(std::make_unique<Printer>(name));
                subscriber->create_datareader(t, q, printers.back().get());
            } else {
                DataWriterQos q = DATAWRITER_QOS_DEFAULT;
                apply(qos, q.reliability(), q.durability(), q.history());
                q.endpoint().history_memory_policy =
                    eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
                q.publish_mode().kind = SYNCHRONOUS_PUBLISH_MODE;
                writers[name] = publisher->create_datawriter(t, q);
            }
        } else if (verb == "start") {
            std::lock_guard<std::mutex> guard(out_lock);
            std::cout << "ready" << std::endl;
        } else if (verb == "write") {
            std::string data, guid;
            long long seq = 0;
            words >> data;
            Raw raw;
            raw.bytes = unhex(data);
            auto w = writers.find(name);
            if (w == writers.end()) {
                std::cerr << "no writer " << name << std::endl;
                continue;
            }
            if (words >> guid >> seq) {
                WriteParams params;
                params.related_sample_identity().writer_guid(guid_from(guid));
                params.related_sample_identity().sequence_number(
                    SequenceNumber_t(static_cast<int32_t>(seq >> 32), static_cast<uint32_t>(seq & 0xffffffff)));
                w->second->write(&raw, params);
            } else {
                w->second->write(&raw);
            }
        }
    }
    participant->delete_contained_entities();
    DomainParticipantFactory::get_instance()->delete_participant(participant);
    return 0;
}
