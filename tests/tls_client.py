#!/usr/bin/python3
"""A gRPC client nobody here wrote (Debian's python3-grpcio) for tls_test: one unary call with raw
bytes over TLS, printed as "CODE DETAILS|HEX-OF-RESPONSE".

  tls_client.py ADDRESS METHOD CA [CERT KEY]    (no CERT/KEY: no client certificate)
"""
import sys

import grpc


def main():
    address, method, ca = sys.argv[1:4]
    cert = key = None
    if len(sys.argv) > 5:
        with open(sys.argv[4], "rb") as f:
            cert = f.read()
        with open(sys.argv[5], "rb") as f:
            key = f.read()
    with open(ca, "rb") as f:
        credentials = grpc.ssl_channel_credentials(f.read(), key, cert)
    with grpc.secure_channel(address, credentials) as channel:
        call = channel.unary_unary(method)
        try:
            response = call(b"", timeout=10)
            print("OK|" + response.hex())
        except grpc.RpcError as e:
            print(f"{e.code().name} {e.details()}|")


if __name__ == "__main__":
    main()
