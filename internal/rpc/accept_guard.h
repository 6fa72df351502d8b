// The accept guard: a server's listening sockets keep accepting when the process runs out of
// file descriptors, and new connections are refused cleanly before it does.
//
// Why: gRPC 1.51's listener (src/core/lib/iomgr/tcp_server_posix.cc) treats any accept4 error
// but EAGAIN/ECONNABORTED as fatal: after one "Failed accept4: Too many open files" it never
// accepts again, even once every socket is closed, while the connections it has keep working.
// gRPC offers no connection limit in that version either. So the guard wraps accept4 for the
// whole process (the program's definition of accept4 takes precedence over libc's for every
// shared library, gRPC's and libmicrohttpd's included; it calls libc's through dlsym):
//
//  - On a port given to BoundConnectionsOn (the gRPC port; rpc::Server does it), a connection
//    accepted onto a descriptor at or above (soft RLIMIT_NOFILE - headroom) is closed at once
//    (the client sees the connection closed, gRPC's UNAVAILABLE) and counted. Descriptors are
//    allocated lowest first, so such a number means at least that many are open: the last
//    `headroom` descriptors stay for files, the CAN socket, the connections the process itself
//    opens, and the other listeners (the metrics port, which bounds its own connections), so
//    that a scrape is still answered while gRPC clients flood the server.
//  - When accept4 fails with EMFILE or ENFILE anyway (the headroom used up by other descriptors),
//    the guard frees its one reserved descriptor, takes the waiting connections off the backlog
//    and closes them, opens the reserve again and reports EAGAIN, which every non-blocking
//    listener (gRPC's among them) takes as "nothing to accept now": it keeps listening.
//
// Blocking listeners see only the first rule (a refused connection is skipped and the next one
// waited for); their EMFILE is returned as it was.
//
// Thread-safety: InstallAcceptGuard once, from main before any listener exists (rpc::Server
// calls it); accept4 is then safe from any thread.
#pragma once

#include <cstdint>

#include "absl/status/status.h"

namespace prometheus {
class Counter;
}

namespace vrc::rpc {

struct AcceptGuardOptions {
  // Descriptors kept free below the soft limit; the effective headroom is at least this and at
  // least 1/16 of the limit, and at most half of it.
  int min_headroom = 64;
  // Raise the soft RLIMIT_NOFILE to the hard limit first (the common container default is a
  // soft limit of 1024 under a much larger hard one).
  bool raise_soft_limit = true;
};

struct AcceptGuardStats {
  int64_t refused_for_headroom = 0;        // closed at accept: the descriptor was in the headroom
  int64_t refused_out_of_descriptors = 0;  // taken off the backlog with the reserve and closed
  int descriptor_limit = 0;                // the soft RLIMIT_NOFILE in force
  int headroom = 0;                        // descriptors below the limit kept free of connections
};

// Installs the guard (idempotent: later calls keep the first options). Errors: INTERNAL naming
// the call when libc's accept4 cannot be found or the reserve descriptor cannot be opened.
absl::Status InstallAcceptGuard(const AcceptGuardOptions& options = {});

// Subjects connections accepted on local TCP `port` to the headroom rule (up to 8 ports; more
// are ignored, INVALID_ARGUMENT then). Thread-safe.
absl::Status BoundConnectionsOn(int port);

// Counters to increment with each refusal (either may be null; not owned, they must outlive the
// process's listeners). With several servers in one process the last call wins.
void SetAcceptGuardCounters(prometheus::Counter* refused_for_headroom,
                            prometheus::Counter* refused_out_of_descriptors);

// Stops incrementing those counters if they are still the ones set (a server that set them calls
// this as it is destroyed, after its listeners closed).
void ClearAcceptGuardCounters(prometheus::Counter* refused_for_headroom,
                              prometheus::Counter* refused_out_of_descriptors);

AcceptGuardStats GetAcceptGuardStats();

}  // namespace vrc::rpc
