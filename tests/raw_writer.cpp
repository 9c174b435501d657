// Raw DDS writer for the hardening tests (issue 16): publishes arbitrary bytes on any DDS
// topic, such as a service's request topic ``rq/<service>Request``, which rclpy cannot name
// (every rclpy topic maps to ``rt/...``). Built and loaded with ctypes by tests/rawdds.py (cached by source hash).
//
// The participant copies the QoS (domain, localhost-only transports, discovery) of the
// rclpy node passed in, so it joins the test run's isolated graph; the payload bytes are sent
// as they are, encapsulation header included, under the type name given.
#include <cstdint>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <rcl/node.h>
#include <rmw_fastrtps_cpp/get_participant.hpp>

using eprosima::fastdds::dds::DataWriter;
using eprosima::fastdds::dds::DataWriterQos;
using eprosima::fastdds::dds::DomainParticipant;
using eprosima::fastdds::dds::DomainParticipantFactory;
using eprosima::fastdds::dds::DomainParticipantQos;
using eprosima::fastdds::dds::Publisher;
using eprosima::fastdds::dds::Topic;
using eprosima::fastdds::dds::TopicDataType;
using eprosima::fastdds::dds::TypeSupport;
using eprosima::fastrtps::rtps::InstanceHandle_t;
using eprosima::fastrtps::rtps::SerializedPayload_t;

namespace {

struct Bytes {
  std::vector<uint8_t> data;
};

constexpr uint32_t kMaxBytes = 65000;

class RawType : public TopicDataType {
 public:
  explicit RawType(const std::string & name) {
    setName(name.c_str());
    m_typeSize = kMaxBytes + 4;
    m_isGetKeyDefined = false;
  }
  bool serialize(void * data, SerializedPayload_t * payload) override {
    auto * b = static_cast<Bytes *>(data);
    if (b->data.size() > payload->max_size) {
      return false;
    }
    std::memcpy(payload->data, b->data.data(), b->data.size());
    payload->length = static_cast<uint32_t>(b->data.size());
    return true;
  }
  bool deserialize(SerializedPayload_t *, void *) override { return false; }
  std::function<uint32_t()> getSerializedSizeProvider(void * data) override {
    return [data]() { return static_cast<uint32_t>(static_cast<Bytes *>(data)->data.size()); };
  }
  void * createData() override { return new Bytes(); }
  void deleteData(void * data) override { delete static_cast<Bytes *>(data); }
  bool getKey(void *, InstanceHandle_t *, bool) override { return false; }
};

struct Writer {
  DomainParticipant * participant = nullptr;
  Publisher * publisher = nullptr;
  Topic * topic = nullptr;
  DataWriter * writer = nullptr;
};

void destroy(Writer * w) {
  if (w->participant != nullptr) {
    w->participant->delete_contained_entities();
    DomainParticipantFactory::get_instance()->delete_participant(w->participant);
  }
  delete w;
}

}  // namespace

extern "C" {

// A reliable, volatile, keep-all writer of ``type_name`` on the DDS topic ``topic_name``
// (taken literally: no ROS prefix) in a participant like the one of the rcl node; NULL on
// failure.
void * raw_writer_create(void * rcl_node, const char * topic_name, const char * type_name) {
  auto * node = static_cast<rcl_node_t *>(rcl_node);
  rmw_node_t * rmw_node = rcl_node_get_rmw_handle(node);
  if (rmw_node == nullptr) {
    return nullptr;
  }
  DomainParticipant * ros = rmw_fastrtps_cpp::get_domain_participant(rmw_node);
  if (ros == nullptr) {
    return nullptr;
  }
  DomainParticipantQos qos = ros->get_qos();
  qos.name("raw_dds_writer");
  auto * w = new Writer();
  w->participant = DomainParticipantFactory::get_instance()->create_participant(
    ros->get_domain_id(), qos);
  if (w->participant == nullptr) {
    destroy(w);
    return nullptr;
  }
  TypeSupport type(new RawType(type_name));
  if (type.register_type(w->participant) != eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
    destroy(w);
    return nullptr;
  }
  w->publisher = w->participant->create_publisher(eprosima::fastdds::dds::PUBLISHER_QOS_DEFAULT);
  w->topic = w->participant->create_topic(topic_name, type_name,
                                          eprosima::fastdds::dds::TOPIC_QOS_DEFAULT);
  if (w->publisher == nullptr || w->topic == nullptr) {
    destroy(w);
    return nullptr;
  }
  DataWriterQos wqos = eprosima::fastdds::dds::DATAWRITER_QOS_DEFAULT;
  wqos.reliability().kind = eprosima::fastdds::dds::RELIABLE_RELIABILITY_QOS;
  wqos.durability().kind = eprosima::fastdds::dds::VOLATILE_DURABILITY_QOS;
  wqos.history().kind = eprosima::fastdds::dds::KEEP_ALL_HISTORY_QOS;
  wqos.data_sharing().off();
  w->writer = w->publisher->create_datawriter(w->topic, wqos);
  if (w->writer == nullptr) {
    destroy(w);
    return nullptr;
  }
  return w;
}

// Number of readers matched (-1 on error).
int raw_writer_matched(void * handle) {
  auto * w = static_cast<Writer *>(handle);
  eprosima::fastdds::dds::PublicationMatchedStatus status;
  if (w->writer->get_publication_matched_status(status) !=
    eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK)
  {
    return -1;
  }
  return status.current_count;
}

// Write ``size`` bytes as one sample; 1 if written.
int raw_writer_write(void * handle, const uint8_t * data, uint32_t size) {
  auto * w = static_cast<Writer *>(handle);
  if (size > kMaxBytes) {
    return 0;
  }
  Bytes b;
  b.data.assign(data, data + size);
  return w->writer->write(&b) ? 1 : 0;
}

// Wait until every sample written is acknowledged by the matched readers (or ``timeout_ms``);
// 1 if acknowledged.
int raw_writer_wait_acked(void * handle, int timeout_ms) {
  auto * w = static_cast<Writer *>(handle);
  eprosima::fastrtps::Duration_t timeout(timeout_ms / 1000, (timeout_ms % 1000) * 1000000u);
  return w->writer->wait_for_acknowledgments(timeout) ==
         eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK ? 1 : 0;
}

void raw_writer_destroy(void * handle) {
  destroy(static_cast<Writer *>(handle));
}

}  // extern "C"
