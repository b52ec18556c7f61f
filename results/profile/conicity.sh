#!/bin/sh
# tan(gamma_e) at 3 mm of S1002/60E1 for every setup of the gauge x inclination sweep
# (docs/profile-results.md). Run from the repository root with PYTHONPATH=. set.
echo "gauge_m,rail_incl,tan_gamma_e_3mm,tan_gamma_e_1mm,tan_gamma_e_2mm,tan_gamma_e_4mm,tan_gamma_e_5mm"
for incl in 0 0.025 0.0333 0.05; do
  for gauge in 1.432 1.433 1.434 1.435 1.436 1.437 1.438 1.439 1.44; do
    .venv/bin/python -m railhunt.contact --set gauge=$gauge --set rail_incl=$incl \
        --amplitudes 1:5:1 --json --out /tmp/railhunt-conicity |
      .venv/bin/python -c "
import json, sys
d = json.load(sys.stdin)
t = {c['amplitude_mm']: c['tan_gamma_e'] for c in d['conicity']}
print('$gauge,$incl,%.5f,%.5f,%.5f,%.5f,%.5f' % (d['tan_gamma_e_3mm'], t[1.0], t[2.0], t[4.0], t[5.0]))"
  done
done
