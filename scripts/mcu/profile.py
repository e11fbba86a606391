#!/usr/bin/env python3
"""Where the control tick's instructions go: reads QEMU's `-d exec,nochain -singlestep` trace
(one line per executed instruction) on stdin, counts the instructions executed inside
`control_tick` (from its entry until the PC is back in the SysTick handler) and attributes them
to source files and lines via `objdump -d -l` of the ELF; memcpy/memset (compiler-builtins)
(the symbols named mem*/aeabi_mem*) are also attributed to the line that called them. usage: profile.py ELF < trace"""
import collections, re, subprocess, sys

elf = sys.argv[1]
syms = subprocess.run(['arm-none-eabi-nm', '-C', '-S', elf], capture_output=True, text=True).stdout
tick = systick = None
mem_ranges = []
for line in syms.splitlines():
    p = line.split(maxsplit=3)
    if len(p) == 4 and 'maglev_mcu::tick::control_tick' in p[3]:
        tick = int(p[0], 16)
    if len(p) == 4 and re.search(r'mem(cpy|set|move)|aeabi_mem', p[3]):
        mem_ranges.append((int(p[0], 16), int(p[0], 16) + int(p[1], 16)))
    if len(p) == 4 and p[3] == 'SysTick':
        systick = (int(p[0], 16), int(p[0], 16) + int(p[1], 16))
if tick is None or systick is None:
    sys.exit('profile: control_tick or SysTick not found in ' + elf)
locs, loc = {}, '?'
dis = subprocess.run(['arm-none-eabi-objdump', '-d', '-l', elf], capture_output=True, text=True).stdout
for line in dis.splitlines():
    m = re.match(r'^(/\S+):(\d+)', line)
    if m:
        path = m.group(1)
        for pre in (r'^.*/rustlib/src/rust/library/', r'^.*/registry/src/[^/]+/', r'^.*/firmware/mcu/\.\./\.\./', r'^/work/main/'):
            path = re.sub(pre, '', path)
        loc = path + ':' + m.group(2)
        continue
    m = re.match(r'^\s+([0-9a-f]+):\t', line)
    if m:
        locs[int(m.group(1), 16)] = loc
pc_re = re.compile(r'\[[0-9a-f]{8}/([0-9a-f]{8})/')
inside, caller, ticks, n = False, '?', 0, 0
by_file, by_line, builtins_by_caller = collections.Counter(), collections.Counter(), collections.Counter()
for line in sys.stdin:
    m = pc_re.search(line)
    if not m:
        continue
    pc = int(m.group(1), 16)
    if pc == tick:
        inside, ticks = True, ticks + 1
    elif systick[0] <= pc < systick[1]:
        inside = False
    if not inside:
        continue
    n += 1
    l = locs.get(pc, '?')
    by_line[l] += 1
    by_file[l.rsplit(':', 1)[0]] += 1
    if any(a <= pc < b for a, b in mem_ranges):
        builtins_by_caller[caller] += 1
    else:
        caller = l
if not ticks:
    sys.exit('profile: control_tick never ran')
print(f'profile: {n} instructions in {ticks} control ticks, {n / ticks:.0f} per tick')
print('by file (per tick, share):')
for k, v in by_file.most_common(15):
    print(f'  {v / ticks:7.0f}  {100 * v / n:5.1f} %  {k}')
print('memcpy/memset by calling line (per tick):')
for k, v in builtins_by_caller.most_common(10):
    print(f'  {v / ticks:7.0f}  {k}')
print('hottest lines (per tick):')
for k, v in by_line.most_common(15):
    print(f'  {v / ticks:7.0f}  {k}')
