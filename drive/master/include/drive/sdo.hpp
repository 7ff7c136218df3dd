#pragma once
/// @file
/// SDO client results: an error value with the CiA 301 abort code and its text.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace drive::canopen {

/// The text CiA 301 (table 22) gives an SDO abort code; "unknown abort code" otherwise.
const char* sdo_abort_text(std::uint32_t code);

/// Why an SDO transfer failed.
struct SdoError {
  enum class Kind : std::uint8_t {
    kAbort,     ///< the server aborted (abort_code says why)
    kTimeout,   ///< no answer within the time-out (the master sent abort 0x05040000)
    kProtocol,  ///< an answer that does not fit the transfer (the master aborted it)
    kBus,       ///< the request could not be sent
  };
  Kind kind = Kind::kProtocol;
  std::uint32_t abort_code = 0;  ///< the CiA 301 abort code (sent or received)
  std::string message;           ///< "node 3 SDO 0x6060:00: abort 0x06090030 (Value range of parameter exceeded)"
};

/// The outcome of one SDO transfer: data on success (uploads), error otherwise.
struct SdoResult {
  std::optional<SdoError> error;
  std::vector<std::uint8_t> data;
  bool ok() const { return !error.has_value(); }
};

}  // namespace drive::canopen
