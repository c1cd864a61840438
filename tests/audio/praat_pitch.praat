# Praat's pitch as the reference for the F0 tests.
# usage: praat --run praat_pitch.praat <wav> <out.txt> <time_step> <floor> <ceiling>
# (absolute paths). Writes "time f0" lines, f0 = 0 where Praat says unvoiced.
form Pitch
  sentence wav
  sentence out
  real time_step 0.01
  real floor 60
  real ceiling 600
endform
Read from file: wav$
To Pitch: time_step, floor, ceiling
n = Get number of frames
writeFileLine: out$, "time f0"
for i to n
  t = Get time from frame number: i
  f = Get value in frame: i, "Hertz"
  if f = undefined
    f = 0
  endif
  appendFileLine: out$, fixed$(t, 6), " ", fixed$(f, 4)
endfor
