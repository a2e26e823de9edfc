// Reading a job's result arrays (.npz, as written by numpy.savez / savez_compressed) in the browser,
// so a scientist can plot and export the raw numbers of any result without extra server code.
// Formats: ZIP (PKWARE APPNOTE 6.3, central directory + local headers, ZIP64 extra field) and
// the NPY format (numpy NEP 1: magic, version, little-endian header length, Python-literal header).

const DTYPES = {
  "f8": [Float64Array, 8], "f4": [Float32Array, 4],
  "i8": [BigInt64Array, 8], "i4": [Int32Array, 4], "i2": [Int16Array, 2], "i1": [Int8Array, 1],
  "u8": [BigUint64Array, 8], "u4": [Uint32Array, 4], "u2": [Uint16Array, 2], "u1": [Uint8Array, 1],
  "b1": [Uint8Array, 1],
};

async function inflateRaw(bytes) {
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate-raw"));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

function zipEntries(bytes) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  // End-of-central-directory record: signature 0x06054b50 within the last 64 KiB + 22 bytes.
  let eocd = -1;
  for (let i = bytes.length - 22; i >= Math.max(0, bytes.length - 65557); i -= 1) {
    if (view.getUint32(i, true) === 0x06054b50) { eocd = i; break; }
  }
  if (eocd < 0) throw new Error("the result file is not a valid .npz archive");
  let count = view.getUint16(eocd + 10, true);
  let offset = view.getUint32(eocd + 16, true);
  if (offset === 0xffffffff || count === 0xffff) {
    // ZIP64 end-of-central-directory locator sits just before the EOCD.
    const loc = eocd - 20;
    if (loc < 0 || view.getUint32(loc, true) !== 0x07064b50) throw new Error("unsupported ZIP64 archive");
    const z64 = Number(view.getBigUint64(loc + 8, true));
    count = Number(view.getBigUint64(z64 + 32, true));
    offset = Number(view.getBigUint64(z64 + 48, true));
  }
  const entries = [];
  for (let n = 0; n < count; n += 1) {
    if (view.getUint32(offset, true) !== 0x02014b50) throw new Error("damaged .npz central directory");
    const method = view.getUint16(offset + 10, true);
    let compSize = view.getUint32(offset + 20, true);
    let size = view.getUint32(offset + 24, true);
    const nameLen = view.getUint16(offset + 28, true);
    const extraLen = view.getUint16(offset + 30, true);
    const commentLen = view.getUint16(offset + 32, true);
    let local = view.getUint32(offset + 42, true);
    const name = new TextDecoder().decode(bytes.subarray(offset + 46, offset + 46 + nameLen));
    // ZIP64 extended information (header id 0x0001): only the fields that overflowed are present.
    let p = offset + 46 + nameLen;
    const end = p + extraLen;
    while (p + 4 <= end) {
      const id = view.getUint16(p, true);
      const len = view.getUint16(p + 2, true);
      if (id === 0x0001) {
        let q = p + 4;
        if (size === 0xffffffff) { size = Number(view.getBigUint64(q, true)); q += 8; }
        if (compSize === 0xffffffff) { compSize = Number(view.getBigUint64(q, true)); q += 8; }
        if (local === 0xffffffff) { local = Number(view.getBigUint64(q, true)); q += 8; }
      }
      p += 4 + len;
    }
    entries.push({ name, method, compSize, size, local });
    offset = end + commentLen;
  }
  return entries.map((e) => {
    const nLen = view.getUint16(e.local + 26, true);
    const xLen = view.getUint16(e.local + 28, true);
    const start = e.local + 30 + nLen + xLen;
    return { ...e, data: bytes.subarray(start, start + e.compSize) };
  });
}

function parseNpy(bytes, name) {
  if (bytes[0] !== 0x93 || String.fromCharCode(...bytes.subarray(1, 6)) !== "NUMPY") {
    throw new Error(`${name} is not a NumPy array`);
  }
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const major = bytes[6];
  const headerLen = major === 1 ? view.getUint16(8, true) : view.getUint32(8, true);
  const headerStart = major === 1 ? 10 : 12;
  const header = new TextDecoder("latin1").decode(bytes.subarray(headerStart, headerStart + headerLen));
  const descr = /'descr':\s*'([^']+)'/.exec(header);
  const fortran = /'fortran_order':\s*(True|False)/.exec(header);
  const shapeM = /'shape':\s*\(([^)]*)\)/.exec(header);
  if (!descr || !shapeM) throw new Error(`${name}: unreadable array header`);
  const shape = shapeM[1].split(",").map((s) => s.trim()).filter(Boolean).map(Number);
  const code = descr[1];
  const order = code[0];
  const kind = code.slice(1);
  const dataStart = headerStart + headerLen;
  const total = shape.reduce((a, b) => a * b, 1);
  if (!DTYPES[kind] || order === ">") {
    return { name, shape, dtype: code, values: null };
  }
  const [Ctor, width] = DTYPES[kind];
  // Copy to an aligned buffer: typed arrays need offsets that are multiples of the element size.
  const raw = bytes.slice(dataStart, dataStart + total * width);
  const typed = new Ctor(raw.buffer, 0, total);
  const values = Ctor === BigInt64Array || Ctor === BigUint64Array ? Array.from(typed, Number) : Array.from(typed);
  return { name, shape, dtype: code, values, fortran: fortran && fortran[1] === "True" };
}

/** Parse .npz bytes → [{name, shape, dtype, values (flat, C order) or null}]. */
export async function readNpz(bytes) {
  const out = [];
  for (const entry of zipEntries(bytes)) {
    let data;
    if (entry.method === 0) data = entry.data;
    else if (entry.method === 8) data = await inflateRaw(entry.data);
    else throw new Error(`unsupported compression in ${entry.name}`);
    out.push(parseNpy(data, entry.name.replace(/\.npy$/, "")));
  }
  return out;
}

/** Column (C order, 2-D) j of an array. */
export function column(arr, j) {
  const [rows, cols] = arr.shape;
  const out = new Array(rows);
  for (let i = 0; i < rows; i += 1) out[i] = arr.fortran ? arr.values[j * rows + i] : arr.values[i * cols + j];
  return out;
}
