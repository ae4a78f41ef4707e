// Framed binary protocol shared with hardware/protocol.py (keep the two in sync).
//
// Frame: [0xA5][version][type][len][payload: len bytes, little-endian][crc16 lo][crc16 hi]
// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0) over
// version, type, len and payload.  Portable C++17 subset: no STL, no heap (fits an AVR).
#pragma once
#include <stddef.h>
#include <stdint.h>

namespace vp {

constexpr uint8_t kStart = 0xA5;
constexpr uint8_t kVersion = 1;
constexpr size_t kHeader = 4;     // start, version, type, len
constexpr size_t kOverhead = 6;   // header + CRC
constexpr size_t kMaxPayload = 48;
constexpr size_t kMaxFrame = kMaxPayload + kOverhead;

enum MsgType : uint8_t {
  // host -> firmware
  MSG_SET_FIELD = 0x01,
  MSG_ZERO = 0x02,
  MSG_HEARTBEAT = 0x03,
  MSG_ESTOP = 0x04,
  MSG_CLEAR_ESTOP = 0x05,
  MSG_STATUS_REQ = 0x06,
  MSG_HELLO = 0x07,
  // firmware -> host
  MSG_READY = 0x81,
  MSG_STATUS = 0x82,
  MSG_FAULT = 0x83,
  MSG_ACK = 0x84,
};

enum FaultCode : uint8_t {
  FAULT_NONE = 0,
  FAULT_CRC = 1,
  FAULT_BAD_FRAME = 2,
  FAULT_WATCHDOG = 3,
  FAULT_ESTOP_LATCHED = 4,
  FAULT_CLAMPED = 5,
  FAULT_ESTOP = 6,
  FAULT_BAD_VALUE = 7,
};

// Payload sizes [bytes].
constexpr uint8_t kSetFieldLen = 29;  // f32 alpha, beta, freq, b0; u8 flags; f32 bx, by, bz
constexpr uint8_t kReadyLen = 6;      // u8 version, u8 coils, u16 watchdog_ms, u16 tick_hz
constexpr uint8_t kStatusLen = 32;    // u8 flags, u8 fault, f32 B[3], f32 I[3], u16 crc, u32 ms
constexpr uint8_t kFaultLen = 2;      // u8 code, u8 info
constexpr uint8_t kAckLen = 1;        // u8 acknowledged type

// STATUS flag bits.
constexpr uint8_t kFlagActive = 1u << 0;
constexpr uint8_t kFlagEstop = 1u << 1;
constexpr uint8_t kFlagWatchdog = 1u << 2;
constexpr uint8_t kFlagSensed = 1u << 3;
constexpr uint8_t kSetFieldUniform = 1u << 0;

uint16_t crc16_ccitt_false(const uint8_t* data, size_t n, uint16_t crc = 0xFFFF);

struct Packet {
  uint8_t type;
  uint8_t len;
  uint8_t payload[kMaxPayload];
};

// Incremental decoder: push bytes, then drain complete frames with next().  Survives garbage
// and CRC errors by dropping one byte and re-scanning for the next start byte.
class Parser {
 public:
  void push(uint8_t b);
  bool next(Packet& out);
  uint32_t crc_errors() const { return crc_errors_; }
  uint32_t garbage_bytes() const { return garbage_; }
  uint32_t bad_headers() const { return bad_headers_; }

 private:
  void drop(size_t k);
  uint8_t buf_[kMaxFrame] = {};
  size_t n_ = 0;
  uint32_t crc_errors_ = 0;
  uint32_t garbage_ = 0;
  uint32_t bad_headers_ = 0;
};

// Writes one frame into out (capacity cap); returns its size or 0 if it does not fit.
size_t encode_frame(uint8_t type, const uint8_t* payload, uint8_t len, uint8_t* out, size_t cap);

void put_u16(uint8_t* p, uint16_t v);
void put_u32(uint8_t* p, uint32_t v);
void put_f32(uint8_t* p, float v);
uint16_t get_u16(const uint8_t* p);
float get_f32(const uint8_t* p);

}  // namespace vp
