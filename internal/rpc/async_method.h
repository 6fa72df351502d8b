// Methods on gRPC's async API, served by rpc::Server's completion-queue threads.
//
// Why: on a sync server a stream message is read by a poller thread and handed to the handler
// thread blocked in Read() (futex and eventfd wake-ups per message). A method on the async API is
// read, answered and written by the one thread that polls its completion queue, so a stream
// message costs fewer system calls and no thread hand-off (the README has the measurements).
//
// Contract: rpc::Server (ServerOptions::async_methods) adds one grpc::ServerCompletionQueue per
// worker thread (--threads) and runs one thread per queue; each queue's tags are processed by
// that thread alone, in completion order, so one call's state needs no lock when all its
// operations go to one queue. Every tag posted on these queues must point to an AsyncTag.
// At shutdown the server stops (its grace period applies to async calls too: they are cancelled
// after it), then the queues are shut down and drained: pending requests complete with ok = false.
#pragma once

#include <grpcpp/grpcpp.h>

namespace vrc::rpc {

class AsyncTag {
 public:
  // The operation this tag was posted with completed; `ok` as CompletionQueue::Next gives it.
  virtual void Proceed(bool ok) = 0;

 protected:
  ~AsyncTag() = default;
};

class AsyncMethod {
 public:
  virtual ~AsyncMethod() = default;
  // Posts the request for the method's next call on `cq`. The server calls it once per queue
  // after it started; the method calls it again as each call arrives, so that one request stays
  // pending per queue.
  virtual void Listen(grpc::ServerCompletionQueue* cq) = 0;
};

}  // namespace vrc::rpc
