#!/usr/bin/env python3
"""Latency of GET /healthz while CLIENTS connections post BODY to ROUTE in a loop
(issue #26 item 5: work that runs on the async workers slows liveness down).

Usage: benches/healthz_under_load.py URL ROUTE BODY_FILE CLIENTS SECONDS

Each client keeps one connection and posts the body again as soon as it has its
answer; the main thread asks /healthz on a fresh connection every 20 ms. Prints the
healthz latencies (p50, p90, p99, max) and the posts' answers by status. Python's
standard library only.
"""

import http.client
import statistics
import sys
import threading
import time
import urllib.parse


def main():
    url, route, body_file, clients, seconds = sys.argv[1:6]
    clients, seconds = int(clients), float(seconds)
    parts = urllib.parse.urlsplit(url)
    host, port = parts.hostname, parts.port
    body = open(body_file, "rb").read()
    stop = time.monotonic() + seconds
    statuses = {}
    lock = threading.Lock()

    def client():
        conn = http.client.HTTPConnection(host, port, timeout=120)
        while time.monotonic() < stop:
            try:
                conn.request("POST", route, body, {"Content-Type": "application/json"})
                response = conn.getresponse()
                response.read()
                status = response.status
                if response.getheader("Connection", "").lower() == "close":
                    conn.close()
                    conn = http.client.HTTPConnection(host, port, timeout=120)
            except OSError as e:
                status = type(e).__name__
                conn.close()
                conn = http.client.HTTPConnection(host, port, timeout=120)
            with lock:
                statuses[status] = statuses.get(status, 0) + 1

    threads = [threading.Thread(target=client, daemon=True) for _ in range(clients)]
    for t in threads:
        t.start()
    time.sleep(min(1.0, seconds / 4))  # let the load build up
    latencies = []
    while time.monotonic() < stop:
        started = time.monotonic()
        conn = http.client.HTTPConnection(host, port, timeout=60)
        conn.request("GET", "/healthz")
        conn.getresponse().read()
        conn.close()
        latencies.append(time.monotonic() - started)
        time.sleep(0.02)
    for t in threads:
        t.join()
    latencies.sort()

    def q(p):
        return latencies[min(len(latencies) - 1, int(p * len(latencies)))] * 1e3

    print(
        f"healthz: {len(latencies)} probes, p50 {q(0.5):.2f} ms, p90 {q(0.9):.2f} ms, "
        f"p99 {q(0.99):.2f} ms, max {latencies[-1] * 1e3:.2f} ms, "
        f"mean {statistics.mean(latencies) * 1e3:.2f} ms"
    )
    print(f"{route} answers by status: {dict(sorted(statuses.items(), key=str))}")


if __name__ == "__main__":
    main()
