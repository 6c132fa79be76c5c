"""A PNG of a rerun recording as the rerun web viewer draws it, in headless Chromium.

    python scripts/screenshot_rrd.py RECORDING.rrd OUT.png [--width 1280 --height 720]
                                     [--wait-seconds 90] [--settle-seconds 10] [--chromium PATH]

The web viewer is a wasm app: after the page has loaded it starts, fetches the recording from `rerun
--serve-web` and draws it with WebGL, which under a software rasteriser takes tens of seconds more. A plain
`chromium --screenshot` fires at page load, on the loading screen, so this drives Chromium over the DevTools
Protocol instead and takes screenshots until the viewer has the recording open and its picture has not changed
for --settle-seconds. Exit 1 when that has not happened within --wait-seconds or the viewer crashed (its last
picture is kept as OUT.last.png), 2 without chromium or the recording."""
import argparse
import asyncio
import base64
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request

from PIL import Image
from tornado.websocket import websocket_connect

RERUN = [sys.executable, '-m', 'rerun_cli']
# No sandbox (as root), no GPU; --enable-unsafe-swiftshader is the opt-in to WebGL on SwiftShader, the software
# rasteriser, that Chromium asks for since it deprecated falling back to it (156 still does so without it); and
# nothing that reaches out to the network, which a closed network refuses.
CHROMIUM_FLAGS = ['--headless', '--no-sandbox', '--disable-gpu', '--enable-unsafe-swiftshader', '--disable-quic',
                  '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync',
                  '--remote-debugging-port=0']
# Where the viewer is: the page's script sets `window._handle` once the viewer has started, and the viewer's
# state (an encoded message of its control API) names an open recording by an `about:recording?...` URL.
VIEWER = """(() => {
  const viewer = window._handle;
  if (!viewer) return 'loading';
  if (viewer.has_panicked()) return 'crashed: ' + viewer.panic_message();
  try {
    return new TextDecoder('latin1').decode(viewer.viewer_state()).includes('about:recording?') ? 'open' : 'started';
  } catch (e) {
    return 'started, its state unreadable: ' + e;
  }
})()"""


def free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def start(command, log):
    """A process in its own group, so that stopping it stops its children too (rerun_cli runs the binary)."""
    return subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)


def stop(process):
    """SIGTERM to the process's group, and SIGKILL to whatever of it is left after 5 s."""
    try:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(5)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        pass
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    process.wait()


def wait_for(what, ready, process, log, timeout=30):
    """`ready()`'s first true value, polled while `process` runs; a dead process or the timeout is an error
    with the tail of its log."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and process.poll() is None:
        value = ready()
        if value:
            return value
        time.sleep(0.2)
    with open(log.name, errors='replace') as f:
        tail = f.read()[-2000:]
    raise RuntimeError(f'{what} did not start (exit code {process.poll()}):\n{tail}')


def web_viewer_up(port):
    try:
        with urllib.request.urlopen(f'http://127.0.0.1:{port}/', timeout=2):
            return True
    except OSError:
        return False


def devtools_port(profile):
    """Chromium writes the port it picked for --remote-debugging-port=0 into its profile."""
    try:
        with open(os.path.join(profile, 'DevToolsActivePort')) as f:
            return int(f.readline())
    except (OSError, ValueError):
        return None


class DevTools:
    """The few calls of the Chrome DevTools Protocol this needs, over one page's websocket."""

    def __init__(self, ws):
        self.ws, self.last_id = ws, 0

    @classmethod
    async def page(cls, port):
        new_tab = urllib.request.Request(f'http://127.0.0.1:{port}/json/new?about:blank', method='PUT')
        with urllib.request.urlopen(new_tab, timeout=10) as reply:
            target = json.load(reply)
        return cls(await websocket_connect(target['webSocketDebuggerUrl'], max_message_size=1 << 28))

    async def call(self, method, **params):
        self.last_id += 1
        await self.ws.write_message(json.dumps({'id': self.last_id, 'method': method, 'params': params}))
        answer = await self.receive(lambda message: message.get('id') == self.last_id)
        if 'error' in answer:
            raise RuntimeError(f'{method}: {answer["error"]}')
        return answer['result']

    async def receive(self, wanted):
        """The first message `wanted` accepts; the others (events) are dropped."""
        while True:
            message = await self.ws.read_message()
            if message is None:
                raise RuntimeError('chromium closed the DevTools connection')
            message = json.loads(message)
            if wanted(message):
                return message

    async def evaluate(self, expression):
        answer = await self.call('Runtime.evaluate', expression=expression, returnByValue=True)
        if 'exceptionDetails' in answer:
            raise RuntimeError(f"the page's script failed: {answer['exceptionDetails']}")
        return answer['result']['value']

    async def screenshot(self):
        return base64.b64decode((await self.call('Page.captureScreenshot', format='png'))['data'])


def blank(png):
    """One colour all over: a canvas that drew nothing."""
    with Image.open(io.BytesIO(png)) as image:
        return image.getcolors(1) is not None


async def watch(port, url, width, height, wait, settle):
    """(the last screenshot, None) once it has stayed the same for `settle` s with the recording open in the
    viewer and is not blank, screenshots taken each second; else (the last one, why not) when the viewer crashed
    or `wait` s have passed."""
    page = await DevTools.page(port)
    await page.call('Emulation.setDeviceMetricsOverride', width=width, height=height, deviceScaleFactor=1,
                    mobile=False)
    await page.call('Page.enable')
    deadline = time.monotonic() + wait
    await page.call('Page.navigate', url=url)
    try:  # a screenshot before the page has replaced about:blank finds no page
        await asyncio.wait_for(page.receive(lambda message: message.get('method') == 'Page.loadEventFired'), wait)
    except asyncio.TimeoutError:
        return await page.screenshot(), f"the viewer's page had not loaded after {wait:g} s"
    last = None
    while True:
        shot, viewer, now = await page.screenshot(), await page.evaluate(VIEWER), time.monotonic()
        if viewer.startswith('crashed'):
            return shot, f'the viewer {viewer}'
        if shot != last or viewer != 'open':
            last, since = shot, now
        elif now - since >= settle and not blank(shot):
            return shot, None
        if now >= deadline:
            return shot, f'the viewer had not drawn the recording, settled, after {wait:g} s (it was {viewer})'
        await asyncio.sleep(1)


def screenshot(recording, out, width, height, wait, settle, chromium):
    """Serve `recording`, open it in `chromium` and write the viewer's picture to `out`; or write its last
    picture to OUT.last.png and return why the viewer never drew. Both processes are stopped in any case."""
    processes = []
    with tempfile.TemporaryDirectory(prefix='screenshot_rrd-', ignore_cleanup_errors=True) as tmp:
        profile = os.path.join(tmp, 'profile')
        try:
            web, grpc = free_port(), free_port()
            with open(os.path.join(tmp, 'rerun.log'), 'w') as log:
                processes.append(start([*RERUN, '--serve-web', '--web-viewer-port', str(web), '--port', str(grpc),
                                        os.path.abspath(recording)], log))
                wait_for('rerun --serve-web', lambda: web_viewer_up(web), processes[-1], log)
            with open(os.path.join(tmp, 'chromium.log'), 'w') as log:
                processes.append(start([chromium, *CHROMIUM_FLAGS, f'--user-data-dir={profile}', 'about:blank'], log))
                port = wait_for('chromium', lambda: devtools_port(profile), processes[-1], log)
            url = f'http://127.0.0.1:{web}/?url=' + urllib.parse.quote(f'rerun+http://127.0.0.1:{grpc}/proxy', safe='')
            png, failure = asyncio.run(watch(port, url, width, height, wait, settle))
        finally:
            for process in reversed(processes):
                stop(process)
    with open(out + '.last.png' if failure else out, 'wb') as f:
        f.write(png)
    return failure


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('recording')
    parser.add_argument('out')
    parser.add_argument('--width', type=int, default=1280)
    parser.add_argument('--height', type=int, default=720)
    parser.add_argument('--wait-seconds', type=float, default=90.0)
    parser.add_argument('--settle-seconds', type=float, default=10.0)
    parser.add_argument('--chromium', default='chromium')
    args = parser.parse_args(argv)
    chromium = shutil.which(args.chromium)
    if chromium is None:
        print(f'no chromium at {args.chromium!r}: install it (apt-get install chromium) or pass --chromium PATH',
              file=sys.stderr)
        return 2
    if not os.path.isfile(args.recording):
        print(f'no recording at {args.recording}', file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))  # stop both processes on kill too
    started = time.monotonic()
    try:
        failure = screenshot(args.recording, args.out, args.width, args.height, args.wait_seconds,
                             args.settle_seconds, chromium)
    except RuntimeError as exc:  # rerun or chromium did not start, or chromium went away
        print(f'screenshot_rrd: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('screenshot_rrd: interrupted', file=sys.stderr)
        return 130
    if failure:
        print(f'screenshot_rrd: {failure}; its last screenshot is {args.out}.last.png', file=sys.stderr)
        return 1
    print(f'{args.out}: {args.width}x{args.height}, {time.monotonic() - started:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
