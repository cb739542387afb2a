#include "occt_session.hpp"

#include <Message.hxx>
#include <Message_Messenger.hxx>

namespace hullform::io::detail {

std::mutex& occt_mutex() {
  static std::mutex mutex;
  return mutex;
}

OcctSession::OcctSession(bool lock) {
  if (lock) lock_ = std::unique_lock<std::mutex>(occt_mutex());
  Message_SequenceOfPrinters& printers = Message::DefaultMessenger()->ChangePrinters();
  saved_ = printers;
  printers.Clear();
}

OcctSession::~OcctSession() { Message::DefaultMessenger()->ChangePrinters() = saved_; }

}  // namespace hullform::io::detail
