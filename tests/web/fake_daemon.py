"""A fake hullformd control socket for hullform-web's tests."""

import json
import socket
import threading


class FakeDaemon:
    """Newline-delimited JSON over a Unix stream socket, as hullformd's control socket."""

    def __init__(self, path, answers):
        self.path = path
        self.answers = answers
        self.commands = []
        self.server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.server.bind(path)
        self.server.listen(16)
        threading.Thread(target=self.accept, daemon=True).start()

    def accept(self):
        while True:
            try:
                conn, _ = self.server.accept()
            except OSError:
                return
            threading.Thread(target=self.answer, args=(conn,), daemon=True).start()

    def answer(self, conn):
        with conn, conn.makefile("rw") as f:
            for line in f:
                request = json.loads(line)
                command = request["command"]
                self.commands.append(command)
                if command not in self.answers:
                    reply = {"id": request["id"], "ok": False, "error": "not allowed"}
                else:
                    result = self.answers[command](request.get("args", {}))
                    reply = {"id": request["id"], "ok": result is not None, "result": result,
                             "error": "no cycle %s" % request.get("args", {}).get("cycle")}
                f.write(json.dumps(reply) + "\n")
                f.flush()

    def close(self):
        self.server.close()
